"""The ``[optimize]`` options of an optimize design (:class:`OptimizeOptions`; re-exported by
:mod:`.schema`, which holds the rest of an adaptive experiment file's schema).

Every option has a default that is the behaviour before it existed, so a stored design or
chooser state that does not name it replays exactly as it did (tests/study/adaptive).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class OptimizeOptions(_Strict):
    """How the Gaussian-process search runs (docs/adaptive.md gives the reasons for each default).

    Attributes:
        initial_trials: seeded scrambled-Sobol trials before the surrogate chooses.
        acquisition: ``ei`` (expected improvement over the best posterior mean), ``ucb``, or
            ``kg`` (the default; the knowledge gradient: the expected gain of the posterior-mean
            argmax; docs/adaptive.md, "Benchmark").
        ucb_beta: the UCB multiplier of the posterior SD (only for ``ucb``).
        stop_probability: stop early once P(incumbent within ``stop_tolerance`` of the best)
            exceeds this; 1.0 never stops early.
        stop_tolerance: rating points (the issue: 0.1).
        noise_sd: the rating noise SD (the paper's SD at the best cell: 0.33).
        signal_sd: prior SD of the rating surface about its mean (rating points).
        length_scale: prior correlation length in normalized units (the box is 0…1 per axis).
        participant_sd: prior SD of a participant's offset in group mode (rating points).
        final_trials: the last trials of the budget present the current recommendation (the
            posterior-mean argmax) again, so the stimulus finally recommended has been measured
            (0: none; docs/adaptive.md, "random 5").
        surrogate: the prior of f. ``matern`` (the default, so that a design or a stored state
            that does not name it replays as before): s²·Matérn-5/2 over the whole box;
            ``additive``: s²·(a·mean of 1-D Matérns per axis + (1 − a)·Matérn over the box),
            a = ``additive_share`` (main effects plus interactions, the paper's ANOVA form);
            ``average``: the Bayesian model average of those two, weighted by their marginal
            likelihood and the prior ``additive_prior`` of the additive one
            (docs/adaptive.md, "Surrogate").
        additive_share: a, the additive part's share of the prior variance s² (``additive``
            and ``average``).
        additive_prior: the additive model's prior probability (``average``).
        average_length_scales: if given, each kernel above is averaged over these length
            scales instead of using ``length_scale`` alone (Bayesian model averaging, weights
            ∝ marginal likelihood × a log-normal prior centred on ``length_scale`` with a
            factor-2 SD); empty (the default): ``length_scale`` alone.
        recommend_length_scale: if given, the recommendation (and the ``final_trials``, and
            the stopping rule) reads a surrogate of the same prior with this correlation
            length instead of ``length_scale``; the trials are still chosen with
            ``length_scale``. None (the default): the chooser's own surrogate
            (docs/adaptive.md, "Recommendation").
        recommend_lcb: the recommendation maximises posterior mean − this × posterior SD
            (0, the default: the posterior-mean argmax).
        recommend_noise_sd: if given, the recommendation (as ``recommend_length_scale``)
            reads a surrogate of the same prior with this rating noise SD instead of
            ``noise_sd``: a larger one shrinks the posterior more where fewer ratings lie
            (docs/adaptive.md, "Session 8"). None (the default): ``noise_sd``.
        recommend_sd_ratio: if given, the recommendation is chosen among the candidates of
            posterior SD ≤ this × the smallest candidate SD (the well-measured ones; 1: the
            best-measured alone). None (the default): every candidate.
        replicate_trials: the trials before the last ``final_trials`` (these many) re-present
            the top candidates: the current recommendation and the presented stimuli of best
            posterior mean (``replicate_candidates`` in all, at least
            ``replication.REPLICATE_SPACING`` apart), whichever one more rating of would most
            raise the expected true mean of the choice among them (the knowledge gradient over
            that set); 0, the default: none (docs/adaptive.md, "Session 7").
        replicate_candidates: how many top candidates the replication stage chooses among.
        replicate_confidence: if above 0, a trial of the replication stage re-presents a top
            candidate only once P(the recommendation is within ``stop_tolerance`` of the best)
            has reached this; before, it is the acquisition's trial. 0 (the default): always.
        censored_ends: a rating at the scale's maximum (minimum) is taken as censored, "the
            latent rating was ≥ max − step/2" (≤ min + step/2), not as exact: every surrogate
            (the chooser's and the recommendation's) is fitted with such ratings replaced by
            the mean of their leave-one-out predictive distribution truncated there, in
            ``surrogate.CENSORED_ROUNDS`` fixed rounds (:func:`.surrogate.censored_ratings`;
            docs/adaptive.md, "Session 8, censored ratings"). False (the default): exact.
        censored_method: how ``censored_ends`` treats them: ``impute`` (above) or ``ep``
            (expectation propagation of the censored likelihood: each becomes a Gaussian
            pseudo-rating with its own, larger noise variance; :func:`.surrogate.censored_fit`).
    """

    initial_trials: int = Field(default=8, ge=1, le=100)
    final_trials: int = Field(default=0, ge=0, le=100)
    acquisition: Literal["ei", "ucb", "kg"] = "kg"
    ucb_beta: float = Field(default=1.0, gt=0, le=10)
    stop_probability: float = Field(default=0.95, gt=0, le=1)
    stop_tolerance: float = Field(default=0.1, gt=0)
    noise_sd: float = Field(default=0.3, gt=0, le=2)
    signal_sd: float = Field(default=0.6, gt=0, le=5)
    length_scale: float = Field(default=0.5, gt=0.02, le=10)
    participant_sd: float = Field(default=0.25, ge=0, le=2)
    surrogate: Literal["matern", "additive", "average"] = "matern"
    additive_share: float = Field(default=0.7, ge=0, le=1)
    additive_prior: float = Field(default=0.5, gt=0, lt=1)
    average_length_scales: list[Annotated[float, Field(gt=0.02, le=10)]] = Field(
        default_factory=list, max_length=5
    )
    recommend_length_scale: float | None = Field(default=None, gt=0.02, le=10)
    recommend_lcb: float = Field(default=0.0, ge=0, le=5)
    recommend_noise_sd: float | None = Field(default=None, gt=0, le=2)
    recommend_sd_ratio: float | None = Field(default=None, ge=1, le=10)
    replicate_trials: int = Field(default=0, ge=0, le=100)
    replicate_candidates: int = Field(default=3, ge=2, le=10)
    replicate_confidence: float = Field(default=0.0, ge=0, lt=1)
    censored_ends: bool = False
    censored_method: Literal["impute", "ep"] = "impute"

    @model_validator(mode="after")
    def _length_scales(self) -> OptimizeOptions:
        if len(set(self.average_length_scales)) != len(self.average_length_scales):
            raise ValueError("average_length_scales has repeated values; list each once")
        return self
