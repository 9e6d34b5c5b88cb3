"""The participant's two endpoints: its screen state and rating the current trial.

Both are scoped to the session the token was paired with, and neither returns parameters.
When the last rating completes the session, the session's participant tokens are revoked: they
expire :data:`DONE_GRACE_S` later, so the tablet can still show "done" but nothing more.
"""

from __future__ import annotations

import asyncio
import time

from fastapi import APIRouter

from backend.api.auth import Principal
from backend.api.deps import ParticipantDep, RuntimeDep, TokensDep
from backend.api.models import ParticipantState, RatingAck, RatingIn
from backend.api.training_views import training_state
from backend.api.two_interval import participant_timing
from backend.api.views import participant_state
from backend.study.states import SessionState

router = APIRouter(prefix="/api/participant", tags=["participant"])

#: After the session completes, how long its tablets may still read their "done" screen [s].
DONE_GRACE_S = 120.0


def _session_of(principal: Principal) -> str:
    assert principal.session_id is not None  # participant principals always carry one
    return principal.session_id


@router.get("/state", response_model=ParticipantState)
async def state(runtime: RuntimeDep, caller: ParticipantDep) -> ParticipantState:
    session_id = _session_of(caller)
    view = await asyncio.to_thread(runtime.service.get_session, session_id)
    state = participant_state(view, runtime.seconds_left(session_id))
    training = await asyncio.to_thread(training_state, runtime.service, view)
    if training is not None:
        return state.model_copy(update={"training": training})
    timing = await asyncio.to_thread(participant_timing, runtime.service, session_id)
    return state if timing is None else state.model_copy(update={"two_interval": timing})


@router.post("/ratings", response_model=RatingAck)
async def rate(
    body: RatingIn, runtime: RuntimeDep, caller: ParticipantDep, tokens: TokensDep
) -> RatingAck:
    """Rate the trial awaiting a rating; answered only after the COMMIT. Retry-safe by key."""
    receipt = await asyncio.to_thread(
        runtime.service.submit_rating,
        _session_of(caller),
        body.trial_id,
        body.value,
        body.idempotency_key,
        "participant",
    )
    if receipt.session_state is SessionState.COMPLETED:
        session_id = _session_of(caller)
        await asyncio.to_thread(tokens.expire_session, session_id, time.time() + DONE_GRACE_S)
    return RatingAck(
        trial_id=receipt.trial_id, value=receipt.value, saved=True, duplicate=receipt.replayed
    )
