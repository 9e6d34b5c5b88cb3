"""Threshold sessions on the console: the QUEST+ posterior (experimenter only: it shows the
stimuli and which interval held the comparison, which the participant's screen never sees).

- ``GET /api/sessions/{id}/adaptive/posterior``: the posterior over threshold α × slope β, the
  threshold's marginal, the estimate (posterior means, α's 95 % interval) and the trial history
  (Δ, order, answer, whether it named the comparison), and every trial's two stimuli.

Any other session answers 404. QUEST+ runs on a worker thread.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import ExperimenterDep, ServiceDep
from backend.model.params import UNITS
from backend.store.service import SessionService

router = APIRouter(prefix="/api/sessions/{session_id}/adaptive", tags=["adaptive"])


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ThresholdEstimateOut(_Model):
    """Posterior mean threshold α (the parameter's unit), its 95 % interval, and slope β."""

    threshold: float
    lower: float
    upper: float
    slope: float


class ThresholdTrialOut(_Model):
    """One answered trial: Δ, whether the comparison came first, the answer, and whether it
    named the comparison."""

    difference: float
    comparison_first: bool
    chosen: str
    correct: bool


class IntervalTrialOut(_Model):
    """One two-interval trial of the session (planned, run or answered): both stimuli in
    presentation order (paper symbols), which held the comparison, and Δ."""

    trial_id: str
    first: dict[str, float]
    second: dict[str, float]
    comparison_first: bool
    difference: float


class PosteriorOut(_Model):
    """``posterior[j][i]`` = P(α = ``thresholds[i]``, β = ``slopes[j]`` | answers)."""

    kind: str = Field(description="Always 'threshold'.")
    parameter: str
    unit: str
    reference: float
    budget: int
    answers: int
    question: str
    stop_reason: str | None
    thresholds: list[float]
    slopes: list[float]
    posterior: list[list[float]]
    marginal: list[float] = Field(description="P(α = thresholds[i]), summed over β.")
    estimate: ThresholdEstimateOut
    history: list[ThresholdTrialOut]
    trials: list[IntervalTrialOut] = Field(description="Every trial's stimuli, in run order.")


def posterior(service: SessionService, session_id: str) -> PosteriorOut:
    from backend.study.adaptive import threshold

    design, row = service.threshold_state(session_id)
    state = threshold.ThresholdState.from_dict(row.state)
    grid = threshold.posterior_grid(state)
    options = design.threshold.threshold
    best = grid.estimate
    return PosteriorOut(
        kind="threshold",
        parameter=options.parameter,
        unit=UNITS[options.parameter],
        reference=options.reference,
        budget=design.threshold.budget,
        answers=row.answers,
        question=design.question,
        stop_reason=row.stop_reason,
        thresholds=list(grid.thresholds),
        slopes=list(grid.slopes),
        posterior=[list(r) for r in grid.posterior],
        marginal=list(grid.marginal),
        estimate=ThresholdEstimateOut(
            threshold=best.threshold, lower=best.threshold_lower, upper=best.threshold_upper,
            slope=best.slope,
        ),
        history=[
            ThresholdTrialOut(
                difference=a.difference, comparison_first=a.comparison_first, chosen=a.chosen,
                correct=a.correct,
            )
            for a in state.history
        ],
        trials=[
            IntervalTrialOut(
                trial_id=trial_id, first=i.first, second=i.second,
                comparison_first=i.comparison_first, difference=i.difference,
            )
            for trial_id, i in service.session_intervals(session_id).items()
        ],
    )  # fmt: skip


@router.get("/posterior", response_model=PosteriorOut)
async def get_posterior(session_id: str, service: ServiceDep, _: ExperimenterDep) -> PosteriorOut:
    """The threshold session's QUEST+ posterior and estimate (404 for any other session)."""
    return await asyncio.to_thread(posterior, service, session_id)
