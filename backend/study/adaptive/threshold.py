"""The ``threshold`` chooser: QUEST+ (``questplus``, Watson 2017) over two-interval trials.

A trial renders the reference (``threshold.reference``) and a comparison (reference + Δ, Δ > 0)
in random order with a pause between them; the participant says which interval was stronger.
The answer is correct when it names the comparison. The psychometric function over Δ is a
Weibull for two alternatives,

    ψ(Δ) = γ + (1 − γ − λ)·(1 − exp(−(Δ/α)^β)),   γ = 0.5,

with threshold α (Δ at which ψ = 0.5 + 0.5·(1 − λ)·0.632, about 81 % correct) and slope β;
λ is the design's lapse rate. QUEST+ keeps the posterior over (α, β) on a grid and picks the Δ
that minimises the expected entropy. The estimate is the posterior mean of α and β.

State is data (:class:`ThresholdState`, ``to_dict``/``from_dict``); ``next_trial`` and
``update`` are pure: the posterior is rebuilt from the answers, and the order of each trial is
drawn from a generator seeded by (design seed, trial number), so a replay gives the same trial.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import questplus

from backend.study.adaptive.schema import ThresholdSpec
from backend.study.errors import RatingRejected

Interval = Literal["first", "second"]
SLOPE_POINTS = 15


@dataclass(frozen=True, slots=True)
class TwoIntervalTrial:
    """What to present: each interval's full model (paper symbols), and which is the comparison.

    Attributes:
        difference: Δ = comparison − reference, in the parameter's unit.
        comparison_first: the comparison is rendered in the first interval.
        first / second: the stimuli of the two intervals (paper symbol → value).
        pause_seconds: the pause between the intervals [s].
    """

    difference: float
    comparison_first: bool
    first: dict[str, float]
    second: dict[str, float]
    pause_seconds: float


@dataclass(frozen=True, slots=True)
class ThresholdAnswer:
    """One answer: the trial's Δ and order, and the interval the participant chose."""

    difference: float
    comparison_first: bool
    chosen: Interval

    @property
    def correct(self) -> bool:
        return (self.chosen == "first") == self.comparison_first


@dataclass(frozen=True, slots=True)
class ThresholdEstimate:
    """Posterior mean threshold α (the parameter's unit) and slope β, with 95 % intervals."""

    threshold: float
    threshold_lower: float
    threshold_upper: float
    slope: float
    trials: int


@dataclass(frozen=True, slots=True)
class ThresholdState:
    spec: ThresholdSpec
    history: tuple[ThresholdAnswer, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "threshold",
            "design": self.spec.model_dump(mode="json"),
            "history": [
                {
                    "difference": a.difference,
                    "comparison_first": a.comparison_first,
                    "chosen": a.chosen,
                }
                for a in self.history
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ThresholdState:
        spec = ThresholdSpec.model_validate(data["design"])
        history = tuple(
            ThresholdAnswer(float(i["difference"]), bool(i["comparison_first"]), i["chosen"])
            for i in data["history"]
        )
        return cls(spec, history)


def start(spec: ThresholdSpec) -> ThresholdState:
    return ThresholdState(spec)


@lru_cache(maxsize=16)
def _domains(spec_json: str) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    spec = ThresholdSpec.model_validate_json(spec_json)
    o = spec.threshold
    low = o.max_difference / 40.0
    differences = tuple(float(v) for v in np.geomspace(low, o.max_difference, o.steps))
    thresholds = tuple(float(v) for v in np.geomspace(low, o.max_difference, 2 * o.steps))
    slopes = tuple(float(v) for v in np.linspace(o.slope_min, o.slope_max, SLOPE_POINTS))
    return differences, thresholds, slopes


def _nearest(values: tuple[float, ...], value: float) -> float:
    return min(values, key=lambda v: abs(v - value))


@lru_cache(maxsize=16)
def _prior_quest(spec_json: str) -> tuple[questplus.QuestPlusWeibull, npt.NDArray[np.float64]]:
    """The QUEST+ object before any answer, and its log-likelihoods as an array indexed
    [outcome (0 correct, 1 incorrect), difference index, threshold, slope] (cached; not mutated).
    """
    spec = ThresholdSpec.model_validate_json(spec_json)
    differences, thresholds, slopes = _domains(spec_json)
    quest = questplus.QuestPlusWeibull(
        intensities=differences,
        thresholds=thresholds,
        slopes=slopes,
        lower_asymptotes=[0.5],
        lapse_rates=[spec.threshold.lapse_rate],
        responses=["Correct", "Incorrect"],
        stim_scale="linear",
    )
    ordered = quest.likelihoods.transpose(
        "response", "intensity", "threshold", "slope", "lower_asymptote", "lapse_rate"
    )
    with np.errstate(divide="ignore"):
        log_likelihood = np.log(np.asarray(ordered.values, dtype=np.float64))[..., 0, 0]
    return quest, log_likelihood


def _quest(state: ThresholdState) -> questplus.QuestPlusWeibull:
    """QUEST+ with the posterior of ``state``'s answers (Bayes' rule over the history at once,
    the same product ``QuestPlus.update`` forms one answer at a time)."""
    spec_json = state.spec.model_dump_json()
    differences, _, _ = _domains(spec_json)
    prior, log_likelihood = _prior_quest(spec_json)
    quest = copy.copy(prior)
    log_posterior = np.log(np.asarray(prior.prior.values, dtype=np.float64)[..., 0, 0])
    for answer in state.history:
        index = differences.index(_nearest(differences, answer.difference))
        log_posterior = log_posterior + log_likelihood[0 if answer.correct else 1, index]
    posterior = np.exp(log_posterior - log_posterior.max())
    posterior /= posterior.sum()
    quest.posterior = prior.prior.copy(data=posterior[..., None, None])
    return quest


def next_trial(state: ThresholdState) -> TwoIntervalTrial:
    """The next two-interval trial; a pure function of ``state``."""
    options = state.spec.threshold
    difference = float(_quest(state).next_intensity)
    rng = np.random.default_rng([state.spec.seed, len(state.history)])
    comparison_first = bool(rng.random() < 0.5)
    reference = {**state.spec.fixed, options.parameter: options.reference}
    comparison = {**reference, options.parameter: float(f"{options.reference + difference:.6g}")}
    first, second = (comparison, reference) if comparison_first else (reference, comparison)
    return TwoIntervalTrial(difference, comparison_first, first, second, options.pause_seconds)


def update(state: ThresholdState, trial: TwoIntervalTrial, chosen: str) -> ThresholdState:
    """The state after the participant chose ``"first"`` or ``"second"`` for ``trial``.

    Raises:
        RatingRejected: ``chosen`` is neither ``"first"`` nor ``"second"``.
    """
    if chosen not in ("first", "second"):
        raise RatingRejected(f"answer must be 'first' or 'second', got {chosen!r}")
    interval: Interval = "first" if chosen == "first" else "second"
    answer = ThresholdAnswer(trial.difference, trial.comparison_first, interval)
    return ThresholdState(state.spec, (*state.history, answer))


def estimate(state: ThresholdState) -> ThresholdEstimate:
    """The posterior mean threshold and slope, with the threshold's 95 % credible interval."""
    quest = _quest(state)
    params = quest.param_estimate
    marginal = np.asarray(quest.marginal_posterior["threshold"], dtype=np.float64)
    thresholds = np.asarray(quest.param_domain["threshold"], dtype=np.float64)
    cumulative = np.cumsum(marginal)
    lower = float(thresholds[int(np.searchsorted(cumulative, 0.025))])
    upper = float(thresholds[min(int(np.searchsorted(cumulative, 0.975)), len(thresholds) - 1)])
    return ThresholdEstimate(
        threshold=float(params["threshold"]),
        threshold_lower=lower,
        threshold_upper=upper,
        slope=float(params["slope"]),
        trials=len(state.history),
    )


def finished(state: ThresholdState) -> bool:
    return len(state.history) >= state.spec.budget


@dataclass(frozen=True, slots=True)
class PosteriorGrid:
    """The QUEST+ posterior over the (threshold α, slope β) grid, for the console's heat map.

    Attributes:
        thresholds: α values (the parameter's unit), ascending.
        slopes: β values, ascending.
        posterior: ``posterior[j][i]`` = P(α = thresholds[i], β = slopes[j] | answers); sums
            to 1.
        marginal: P(α = thresholds[i] | answers), summed over β.
        estimate: the posterior mean α and β with α's 95 % interval.
    """

    thresholds: tuple[float, ...]
    slopes: tuple[float, ...]
    posterior: tuple[tuple[float, ...], ...]
    marginal: tuple[float, ...]
    estimate: ThresholdEstimate


def posterior_grid(state: ThresholdState) -> PosteriorGrid:
    """The posterior of ``state``'s answers on the design's (α, β) grid."""
    quest = _quest(state)
    joint = np.asarray(
        quest.posterior.transpose("slope", "threshold", "lower_asymptote", "lapse_rate").values,
        dtype=np.float64,
    )[..., 0, 0]
    _, thresholds, slopes = _domains(state.spec.model_dump_json())
    return PosteriorGrid(
        thresholds=thresholds,
        slopes=slopes,
        posterior=tuple(tuple(float(v) for v in row) for row in joint),
        marginal=tuple(float(v) for v in joint.sum(axis=0)),
        estimate=estimate(state),
    )
