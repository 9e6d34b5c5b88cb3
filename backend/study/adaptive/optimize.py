"""The ``optimize`` chooser: the next stimulus from the ratings so far, and the recommendation.

The state is data, not an object with a life: :class:`OptimizeState` holds the design and the
answer history and converts to and from JSON-serialisable dicts (``to_dict``/``from_dict``), so
the lab can persist it after every answer. Every function here is pure: ``next_trial(state)``
depends only on the state (random choices seeded by the design's seed and the trial number), so
a state rebuilt from the stored answers gives the same next trial as one never out of memory.

The procedure (docs/adaptive.md):
1. ``initial_trials`` stimuli of a scrambled Sobol sequence (``scipy.stats.qmc``, design seed).
2. Then, for each trial, the GP surrogate (:mod:`.surrogate`, the design's prior) is conditioned
   on every rating (those at the scale's ends as censored, with ``censored_ends``) and the
   stimulus maximising the acquisition is chosen among a fixed Sobol candidate set, points
   around the current best posterior mean, the presented stimuli and that best point's
   projections onto every face, edge and corner of the box: the knowledge gradient (``kg``,
   the default: the expected gain of the posterior-mean argmax from one more rating), expected
   improvement over the best posterior mean at a presented stimulus (``ei``), or UCB μ + β·σ.
   The ``replicate_trials`` before the last ``final_trials`` (which present the
   recommendation) re-present a top candidate (:mod:`.replication`; off by default).
3. The session stops at the budget, or once the posterior probability that the incumbent is
   within ``stop_tolerance`` of the best exceeds ``stop_probability``.
4. The recommendation is the argmax of the posterior mean over a dense candidate set (with the
   presented stimuli and the boundary projections of its best point), with its 95 % credible
   interval.

Group mode: answers carry a participant code; all participants share f, each has an offset b_p.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

import numpy as np
from scipy.stats import norm
from threadpoolctl import ThreadpoolController

from backend.study.adaptive import knowledge_gradient as kg
from backend.study.adaptive import replication, surrogate
from backend.study.adaptive.schema import OptimizeSpec
from backend.study.adaptive.space import FloatArray, ParameterSpace, projections, sobol
from backend.study.errors import RatingRejected
from backend.study.scale import RatingScale

#: Candidate set sizes: the acquisition's Sobol set, the local cloud around the best mean, and
#: the recommendation's dense set.
ACQUISITION_CANDIDATES = 1024
LOCAL_CANDIDATES = 256
LOCAL_SPREAD = 0.07
RECOMMEND_CANDIDATES = 4096
#: Joint posterior draws for the stopping probability.
STOP_DRAWS = 256
STOP_CANDIDATES = 256


P = ParamSpec("P")
R = TypeVar("R")
#: The chooser's linear algebra is small (tens of ratings × about a thousand candidates): on a
#: loaded machine a multi-threaded BLAS spends more time handing work out than doing it
#: (measured on the lab's two cores under load: a 54 × 1300 triangular solve 28 ms with the
#: default threads, 5 ms with one). ``next_trial`` and ``recommend`` run with one BLAS thread.
_BLAS = ThreadpoolController()


def _one_blas_thread(function: Callable[P, R]) -> Callable[P, R]:
    @functools.wraps(function)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with _BLAS.limit(limits=1, user_api="blas"):
            return function(*args, **kwargs)

    return wrapper


@dataclass(frozen=True, slots=True)
class Answer:
    """One committed rating: the presented stimulus (paper symbols), the rating, who gave it."""

    stimulus: Mapping[str, float]
    rating: float
    participant: str = "P1"


@dataclass(frozen=True, slots=True)
class Recommendation:
    """The best stimulus by posterior mean.

    Attributes:
        stimulus: paper symbol → value (its unit).
        mean: posterior mean rating there.
        lower / upper: the 95 % credible interval of the mean rating there.
        probability_best: P(its true mean is within ``stop_tolerance`` of the best).
    """

    stimulus: dict[str, float]
    mean: float
    lower: float
    upper: float
    probability_best: float


@dataclass(frozen=True, slots=True)
class OptimizeState:
    """The chooser's whole state: the design and every answer, in order."""

    spec: OptimizeSpec
    history: tuple[Answer, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable: ``kind``, ``design`` and ``history`` (stimulus, rating,
        participant per answer)."""
        return {
            "kind": "optimize",
            "design": self.spec.model_dump(mode="json"),
            "history": [
                {"stimulus": dict(a.stimulus), "rating": a.rating, "participant": a.participant}
                for a in self.history
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> OptimizeState:
        spec = OptimizeSpec.model_validate(data["design"])
        history = tuple(
            Answer(
                stimulus={k: float(v) for k, v in item["stimulus"].items()},
                rating=float(item["rating"]),
                participant=str(item["participant"]),
            )
            for item in data["history"]
        )
        return cls(spec, history)


def start(spec: OptimizeSpec) -> OptimizeState:
    """The state before the first trial."""
    return OptimizeState(spec)


def _scale(spec: OptimizeSpec) -> RatingScale:
    return RatingScale(spec.scale.min, spec.scale.max, spec.scale.step, anchors=())


def update(state: OptimizeState, answer: Answer) -> OptimizeState:
    """The state after one more committed rating.

    Raises:
        RatingRejected: a rating off the design's scale, or a stimulus outside the box.
    """
    rating = _scale(state.spec).validate(answer.rating)
    space = ParameterSpace.of(state.spec)
    if set(answer.stimulus) != set(space.symbols):
        raise RatingRejected(
            f"answer stimulus has {sorted(answer.stimulus)}; expected {sorted(space.symbols)}"
        )
    u = space.to_unit(dict(answer.stimulus))
    if not np.all((u >= -1e-9) & (u <= 1 + 1e-9)):
        raise RatingRejected(f"answer stimulus {dict(answer.stimulus)} is outside the design box")
    kept = Answer(dict(answer.stimulus), rating, answer.participant)
    return OptimizeState(state.spec, (*state.history, kept))


def _participants(state: OptimizeState) -> dict[str, int]:
    index: dict[str, int] = {}
    for answer in state.history:
        index.setdefault(answer.participant, len(index))
    return index


Model = surrogate.Surrogate | surrogate.Averaged


def _fit(
    state: OptimizeState,
    space: ParameterSpace,
    length_scale: float | None = None,
    noise_sd: float | None = None,
) -> Model:
    """The surrogate of the design's prior conditioned on every answer; ``length_scale`` and
    ``noise_sd``, if given, replace the design's ℓ and σ (the recommendation's own,
    ``recommend_length_scale`` and ``recommend_noise_sd``)."""
    options = state.spec.optimize
    if length_scale is not None:
        options = options.model_copy(
            update={"length_scale": length_scale, "average_length_scales": []}
        )
    if noise_sd is not None:
        options = options.model_copy(update={"noise_sd": noise_sd})
    who = _participants(state)
    u = np.array([space.to_unit(dict(a.stimulus)) for a in state.history])
    ratings = np.array([a.rating for a in state.history])
    participants = np.array([who[a.participant] for a in state.history], dtype=np.int64)

    def one(y: FloatArray, share: float, ls: float, sites: surrogate.Sites) -> surrogate.Surrogate:
        return surrogate.fit(
            u, y, participants, signal_sd=options.signal_sd, length_scale=ls, sites=sites,
            noise_sd=options.noise_sd, participant_sd=options.participant_sd, additive_share=share,
        )  # fmt: skip

    shares = {
        "matern": ((0.0, 1.0),),
        "additive": ((options.additive_share, 1.0),),
        "average": ((0.0, 1.0 - options.additive_prior),
                    (options.additive_share, options.additive_prior)),
    }[options.surrogate]  # fmt: skip
    lengths = [  # ℓ alone (prior weight 1) or the average's log-normal prior about it
        (v, math.exp(-0.5 * (math.log(v / options.length_scale) / math.log(2.0)) ** 2))
        for v in options.average_length_scales or [options.length_scale]
    ]

    def build(ratings: FloatArray, sites: surrogate.Sites = None) -> Model:
        if not options.average_length_scales and len(shares) == 1:
            return one(ratings, shares[0][0], options.length_scale, sites)
        members = [(one(ratings, a, v, sites), pa * pv) for a, pa in shares for v, pv in lengths]
        return surrogate.average(tuple(m for m, _ in members), tuple(p for _, p in members))

    if options.censored_ends:  # ratings at the scale's ends as censored (docs/adaptive.md)
        scale, how = state.spec.scale, options.censored_method
        ends, sd = (scale.min, scale.max, scale.step / 2), options.noise_sd
        return surrogate.fit_censored(build, u, ratings, participants, ends, sd, how)
    return build(ratings)


def _recommendation_model(state: OptimizeState, space: ParameterSpace, chooser: Model) -> Model:
    """The surrogate the recommendation is read from: the chooser's own (``chooser``), or,
    with ``recommend_length_scale`` or ``recommend_noise_sd`` set, the same prior with that ℓ
    or σ (docs/adaptive.md, "Recommendation", "Session 8")."""
    options = state.spec.optimize
    scale, noise = options.recommend_length_scale, options.recommend_noise_sd
    return chooser if scale is None and noise is None else _fit(state, space, scale, noise)


def fit_surrogate(state: OptimizeState) -> Model:
    """The surrogate conditioned on every answer of ``state`` (for the console and analysis);
    its inputs are the box's normalized coordinates (:class:`ParameterSpace`)."""
    return _fit(state, ParameterSpace.of(state.spec))


def _presented(state: OptimizeState, space: ParameterSpace) -> FloatArray:
    return np.array([space.to_unit(dict(a.stimulus)) for a in state.history])


@_one_blas_thread
def next_trial(state: OptimizeState, participant: str = "P1") -> dict[str, float]:
    """The stimulus (paper symbol → value) to present next to ``participant``.

    A pure function of ``state`` and ``participant``: the same history gives the same stimulus.
    """
    spec = state.spec
    space = ParameterSpace.of(spec)
    n = len(state.history)
    if n < spec.optimize.initial_trials:
        return space.from_unit(sobol(space.dimension, spec.seed, spec.optimize.initial_trials)[n])
    model = _fit(state, space)
    who = _participants(state).get(participant, -1)
    if n >= spec.budget - spec.optimize.final_trials:
        # the last trials measure the current recommendation (the posterior-mean argmax)
        return space.from_unit(_recommended(state, space, model, who))
    if n >= spec.budget - spec.optimize.final_trials - spec.optimize.replicate_trials:
        again = _replication_trial(state, space, model, who)
        if again is not None:
            return space.from_unit(again)
    presented = _presented(state, space)
    rng = np.random.default_rng([spec.seed, n])
    base = sobol(space.dimension, spec.seed + 1, ACQUISITION_CANDIDATES)
    mean_base, _ = model.predict(base, who)
    local = np.clip(
        base[int(np.argmax(mean_base))]
        + rng.normal(0.0, LOCAL_SPREAD, (LOCAL_CANDIDATES, space.dimension)),
        0.0,
        1.0,
    )
    candidates = np.vstack([base, local, presented, projections(base[int(np.argmax(mean_base))])])
    mean, sd = model.predict(candidates, who)
    options = spec.optimize
    if options.acquisition == "kg":
        if isinstance(model, surrogate.Averaged):
            score = kg.averaged_knowledge_gradient(
                model, candidates, mean, sd, who, options.noise_sd
            )
        else:
            score = kg.knowledge_gradient(model, candidates, mean, sd, who, options.noise_sd)
    elif options.acquisition == "ucb":
        score = mean + options.ucb_beta * sd
    else:
        incumbent = float(np.max(model.predict(presented, who)[0]))
        gap = mean - incumbent
        z = gap / np.maximum(sd, 1e-12)
        score = gap * norm.cdf(z) + sd * norm.pdf(z)
    return space.from_unit(candidates[int(np.argmax(score))])


def _recommend_candidates(
    state: OptimizeState, space: ParameterSpace, model: Model, who: int
) -> FloatArray:
    base = sobol(space.dimension, state.spec.seed + 2, RECOMMEND_CANDIDATES)
    presented = _presented(state, space)
    coarse = np.vstack([base, presented])
    best = coarse[int(np.argmax(model.predict(coarse, who)[0]))]
    rng = np.random.default_rng([state.spec.seed, len(state.history), 1])
    local = np.clip(
        best + rng.normal(0.0, LOCAL_SPREAD / 2, (LOCAL_CANDIDATES, space.dimension)), 0.0, 1.0
    )
    return np.vstack([coarse, local, projections(best)])


def _best_of(
    state: OptimizeState, model: Model, candidates: FloatArray, who: int
) -> FloatArray:
    """The candidate of largest posterior mean − ``recommend_lcb`` × posterior SD (0, the
    default: the posterior-mean argmax), among those of posterior SD ≤ ``recommend_sd_ratio``
    × the smallest candidate SD, if set (the well-measured ones)."""
    mean, sd = model.predict(candidates, who)
    options = state.spec.optimize
    score = mean - options.recommend_lcb * sd if options.recommend_lcb > 0 else mean
    if options.recommend_sd_ratio is not None:
        score = np.where(sd <= options.recommend_sd_ratio * float(np.min(sd)), score, -np.inf)
    return np.asarray(candidates[int(np.argmax(score))], dtype=np.float64)


def _recommended(
    state: OptimizeState, space: ParameterSpace, chooser: Model, who: int
) -> FloatArray:
    """The recommendation now (normalized; before snapping), from the chooser's fitted model."""
    model = _recommendation_model(state, space, chooser)
    return _best_of(state, model, _recommend_candidates(state, space, model, who), who)


def _replication_trial(
    state: OptimizeState, space: ParameterSpace, chooser: Model, who: int
) -> FloatArray | None:
    """The replication stage's trial (:mod:`.replication`), or None (the acquisition's trial)
    while P(the recommendation within ``stop_tolerance`` of the best) < ``replicate_confidence``."""
    options = state.spec.optimize
    model = _recommendation_model(state, space, chooser)
    candidates = _recommend_candidates(state, space, model, who)
    best = space.snap(_best_of(state, model, candidates, who))
    gate = options.replicate_confidence
    if gate > 0 and _probability_best(state, model, candidates, best, who) < gate:
        return None
    top = replication.top_candidates(
        best, _presented(state, space), chooser, who, options.replicate_candidates
    )
    return replication.choose(top, chooser, who, options.noise_sd)


def _probability_best(
    state: OptimizeState,
    model: Model,
    candidates: FloatArray,
    incumbent: FloatArray,
    who: int,
) -> float:
    """P(f(incumbent) ≥ max f − tolerance) from joint posterior draws (seeded)."""
    mean, sd = model.predict(candidates, who)
    top = candidates[np.argsort(-(mean + 2.0 * sd))[:STOP_CANDIDATES]]
    points = np.vstack([incumbent[None, :], top])
    seed = state.spec.seed + len(state.history)
    draws = model.sample(points, STOP_DRAWS, seed=seed, participant=who)
    within = draws[0] >= draws.max(axis=0) - state.spec.optimize.stop_tolerance
    return float(np.mean(within))


@_one_blas_thread
def recommend(state: OptimizeState, participant: str | None = None) -> Recommendation:
    """The posterior-mean argmax for ``participant`` (``None``: the group surface f).

    Raises:
        ValueError: no answers yet.
    """
    if not state.history:
        raise ValueError("no ratings yet: nothing to recommend")
    space = ParameterSpace.of(state.spec)
    model = _recommendation_model(state, space, _fit(state, space))
    who = -1 if participant is None else _participants(state).get(participant, -1)
    candidates = _recommend_candidates(state, space, model, who)
    chosen = space.snap(_best_of(state, model, candidates, who))
    chosen_mean, chosen_sd = model.predict(chosen[None, :], who)
    probability = _probability_best(state, model, candidates, chosen, who)
    m, s = float(chosen_mean[0]), float(chosen_sd[0])
    return Recommendation(
        stimulus=space.from_unit(chosen),
        mean=m,
        lower=m - 1.96 * s,
        upper=m + 1.96 * s,
        probability_best=probability,
    )


def finished(state: OptimizeState) -> bool:
    """Whether the session is over: the budget is spent or the stopping rule holds."""
    spec = state.spec
    n = len(state.history)
    if n >= spec.budget:
        return True
    if n < max(spec.optimize.initial_trials, 2) or spec.optimize.stop_probability >= 1.0:
        return False
    return recommend(state).probability_best > spec.optimize.stop_probability
