"""Adaptive sessions on the console: the chooser's state and the surrogate's heat map
(experimenter only: both show parameters, so the participant's screen never sees them).

- ``GET /api/sessions/{id}/adaptive``: the design's searched parameters, budget, answers so far,
  why it stopped, and the current recommendation with its 95 % credible interval; in group mode
  (``pooled``) also the pool (answers, participants, sessions) and the group's recommendation.
- ``GET /api/sessions/{id}/adaptive/surface?x=T_smax&y=J&points=24&of=participant``: the
  posterior mean and SD over two searched parameters, the others held at the incumbent, with the
  incumbent and the presented stimuli (:func:`backend.study.adaptive.posterior.posterior_grid`):
  of this session's participant (their offset added) or of the group (``of=group``).

A grid session answers 404 on both. The surrogate is fitted on a worker thread.
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING, Annotated, Literal

from fastapi import APIRouter, Query
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import ExperimenterDep, ServiceDep
from backend.model.params import UNITS
from backend.store.adaptive import ChooserRow, own_answers
from backend.store.service import SessionService
from backend.study.adaptive.lab import AdaptiveDesign

if TYPE_CHECKING:
    from backend.study.adaptive.optimize import OptimizeState, Recommendation

#: Accepted grid sizes (as :mod:`backend.study.adaptive.posterior`, not imported here: it
#: imports scikit-learn, which the server loads on the first adaptive request only).
MIN_POINTS, MAX_POINTS = 2, 64

router = APIRouter(prefix="/api/sessions/{session_id}/adaptive", tags=["adaptive"])


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SearchedParameterOut(_Model):
    """One searched parameter: its box (``min``…``max``, its ``unit``) and axis scale."""

    symbol: str
    unit: str
    min: float
    max: float
    scale: Literal["linear", "log"]


class RecommendationOut(_Model):
    """The posterior-mean argmax: its stimulus, mean rating and 95 % credible interval, and
    P(its true mean is within the design's stop tolerance of the best)."""

    stimulus: dict[str, float]
    mean: float
    lower: float
    upper: float
    probability_best: float


class PoolOut(_Model):
    """What a group-mode session's surrogate holds: the answers of every session of its design
    (name and version) committed up to this session's last answer."""

    answers: int
    participants: int
    sessions: int


class AdaptiveOut(_Model):
    kind: Literal["optimize"]
    parameters: list[SearchedParameterOut]
    fixed: dict[str, float]
    budget: int
    answers: int = Field(description="This session's own answers (the budget counts them).")
    stop_reason: str | None = Field(description="Why the stopping rule ended the session.")
    recommendation: RecommendationOut | None = Field(
        description="This participant's (their offset added in group mode); None before the "
        "first answer."
    )
    pooled: bool = Field(description="Group mode: the surrogate holds every participant's answers.")
    pool: PoolOut | None = Field(description="Group mode only: what the surrogate holds.")
    group_recommendation: RecommendationOut | None = Field(
        description="Group mode only: the group surface's (no offset); None before any answer."
    )


class PresentedOut(_Model):
    x: float
    y: float
    rating: float
    own: bool = Field(description="Rated by this session's participant (group mode: or another).")


class SurfaceOut(_Model):
    """``mean[j][i]`` and ``sd[j][i]`` [rating points] are at ``x_values[i]``, ``y_values[j]``."""

    x: str
    y: str
    x_scale: Literal["linear", "log"]
    y_scale: Literal["linear", "log"]
    x_values: list[float]
    y_values: list[float]
    mean: list[list[float]]
    sd: list[list[float]]
    held: dict[str, float] = Field(description="The other parameters, at the incumbent.")
    incumbent: RecommendationOut
    presented: list[PresentedOut]
    answers: int = Field(description="The answers the surrogate holds (the pool's, if pooled).")
    of: Literal["participant", "group"] = Field(
        description="Whose surface: this participant's (their offset added) or the group's."
    )
    pooled: bool


def _state(
    service: SessionService, session_id: str
) -> tuple[AdaptiveDesign, ChooserRow, OptimizeState]:
    from backend.study.adaptive.optimize import OptimizeState

    design, row = service.adaptive_state(session_id)
    return design, row, OptimizeState.from_dict(row.state)


def _recommendation(best: Recommendation) -> RecommendationOut:
    return RecommendationOut(
        stimulus=best.stimulus, mean=best.mean, lower=best.lower, upper=best.upper,
        probability_best=best.probability_best,
    )  # fmt: skip


def adaptive_info(service: SessionService, session_id: str) -> AdaptiveOut:
    from backend.study.adaptive import optimize

    design, row, state = _state(service, session_id)
    spec = design.adaptive
    pool = row.state.get("pool")
    participant = None if pool is None else str(pool["participant"])
    best = optimize.recommend(state, participant) if state.history else None
    group = optimize.recommend(state) if pool is not None and state.history else None
    return AdaptiveOut(
        kind="optimize",
        parameters=[
            SearchedParameterOut(
                symbol=s, unit=UNITS[s], min=p.lower, max=p.upper, scale=p.scale
            )
            for s, p in spec.parameters.items()
        ],
        fixed=dict(spec.fixed),
        budget=spec.budget,
        answers=own_answers(row),
        stop_reason=row.stop_reason,
        recommendation=None if best is None else _recommendation(best),
        pooled=pool is not None,
        pool=None if pool is None else PoolOut(
            answers=row.answers, participants=int(pool["participants"]),
            sessions=int(pool["sessions"]),
        ),
        group_recommendation=None if group is None else _recommendation(group),
    )  # fmt: skip


def surface(
    service: SessionService,
    session_id: str,
    x: str,
    y: str,
    points: int,
    of: Literal["participant", "group"] = "participant",
) -> SurfaceOut:
    from backend.study.adaptive.posterior import posterior_grid

    design, row, state = _state(service, session_id)
    pool = row.state.get("pool")
    # a session outside group mode has one participant: its surface is the group's
    participant = state.history[0].participant if state.history else None
    if pool is not None:
        participant = str(pool["participant"])
    grid = posterior_grid(state, x, y, points, participant if of == "participant" else None)
    best = grid.incumbent
    return SurfaceOut(
        x=grid.x,
        y=grid.y,
        x_scale=design.adaptive.parameters[x].scale,
        y_scale=design.adaptive.parameters[y].scale,
        x_values=list(grid.x_values),
        y_values=list(grid.y_values),
        mean=[list(r) for r in grid.mean],
        sd=[list(r) for r in grid.sd],
        held=grid.held,
        incumbent=_recommendation(best),
        presented=[
            PresentedOut(x=a, y=b, rating=r, own=answer.participant == participant)
            for (a, b, r), answer in zip(grid.presented, state.history, strict=True)
        ],
        answers=row.answers,
        of=of,
        pooled=pool is not None,
    )  # fmt: skip


@router.get("", response_model=AdaptiveOut)
async def get_adaptive(session_id: str, service: ServiceDep, _: ExperimenterDep) -> AdaptiveOut:
    """The adaptive session's chooser: parameters, budget, answers, recommendation (404 for a
    grid session)."""
    return await asyncio.to_thread(adaptive_info, service, session_id)


@router.get("/surface", response_model=SurfaceOut)
async def get_surface(
    session_id: str,
    service: ServiceDep,
    _: ExperimenterDep,
    x: Annotated[str, Query(min_length=1, max_length=16, description="A searched parameter.")],
    y: Annotated[str, Query(min_length=1, max_length=16, description="Another one.")],
    points: Annotated[int, Query(ge=MIN_POINTS, le=MAX_POINTS)] = 24,
    of: Annotated[
        Literal["participant", "group"],
        Query(description="This participant's surface (their offset added) or the group's."),
    ] = "participant",
) -> SurfaceOut:
    """The posterior mean and SD over ``x`` × ``y`` (the others at the incumbent); 409 before
    the first answer."""
    return await asyncio.to_thread(surface, service, session_id, x, y, points, of)
