"""The participant's two endpoints: its screen state and rating the current trial.

Both are scoped to the session the token was paired with, and neither returns parameters.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter

from backend.api.auth import Principal
from backend.api.deps import ParticipantDep, RuntimeDep
from backend.api.models import ParticipantState, RatingAck, RatingIn
from backend.api.views import participant_state

router = APIRouter(prefix="/api/participant", tags=["participant"])


def _session_of(principal: Principal) -> str:
    assert principal.session_id is not None  # participant principals always carry one
    return principal.session_id


@router.get("/state", response_model=ParticipantState)
async def state(runtime: RuntimeDep, caller: ParticipantDep) -> ParticipantState:
    session_id = _session_of(caller)
    view = await asyncio.to_thread(runtime.service.get_session, session_id)
    return participant_state(view, runtime.seconds_left(session_id))


@router.post("/ratings", response_model=RatingAck)
async def rate(body: RatingIn, runtime: RuntimeDep, caller: ParticipantDep) -> RatingAck:
    """Rate the trial awaiting a rating; answered only after the COMMIT. Retry-safe by key."""
    receipt = await asyncio.to_thread(
        runtime.service.submit_rating,
        _session_of(caller),
        body.trial_id,
        body.value,
        body.idempotency_key,
        "participant",
    )
    return RatingAck(
        trial_id=receipt.trial_id, value=receipt.value, saved=True, duplicate=receipt.replayed
    )
