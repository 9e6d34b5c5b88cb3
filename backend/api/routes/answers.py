"""The participant's answers to a trial's questions (training mode, issue 13).

Scoped to the session the token was paired with, answered only after the COMMIT, retry-safe by
key. When the last answers complete the session its participant tokens expire after the same
grace as ratings, long enough for the tablet to show the done screen (and an exam's score).
"""

from __future__ import annotations

import asyncio
import time

from fastapi import APIRouter

from backend.api.deps import ParticipantDep, RuntimeDep, TokensDep
from backend.api.routes.participant import DONE_GRACE_S, _session_of
from backend.api.training_models import AgainAck, AgainIn, AnswersAck, AnswersIn
from backend.study.states import SessionState

router = APIRouter(prefix="/api/participant", tags=["participant"])


@router.post("/answers", response_model=AnswersAck)
async def answer(
    body: AnswersIn, runtime: RuntimeDep, caller: ParticipantDep, tokens: TokensDep
) -> AnswersAck:
    """Answer the questions of the trial awaiting its answers. Errors name the field
    (``answers.<question>``) and what it accepts."""
    session_id = _session_of(caller)
    receipt = await asyncio.to_thread(
        runtime.service.submit_answers,
        session_id,
        body.trial_id,
        body.answers,
        body.idempotency_key,
        "participant",
    )
    if receipt.session_state is SessionState.COMPLETED and not receipt.replayed:
        await asyncio.to_thread(tokens.expire_session, session_id, time.time() + DONE_GRACE_S)
    return AnswersAck(
        trial_id=receipt.trial_id,
        answers=dict(receipt.answers),
        saved=True,
        duplicate=receipt.replayed,
    )


@router.post("/again", response_model=AgainAck)
async def feel_again(body: AgainIn, runtime: RuntimeDep, caller: ParticipantDep) -> AgainAck:
    """Practice: feel an answered case again, next, with its truth shown (it counts in no score
    or export); 409 in an exam, before the case is answered or while a case runs."""
    trial_id = await asyncio.to_thread(
        runtime.service.feel_again, _session_of(caller), body.trial_id, "participant"
    )
    return AgainAck(trial_id=trial_id)
