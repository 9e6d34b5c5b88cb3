"""Session and trial states, and which action each state allows.

Session: ``created → ready → running → awaiting_rating → ready → … → completed``, with
``paused`` reachable from created, ready and awaiting_rating (resume returns to where it was).
A running trial that is interrupted (fault, e-stop, experimenter) goes back to the queue and the
session to ``ready``. An action a state does not allow raises :class:`InvalidTransition`; nothing
changes silently.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Final

from backend.study.errors import InvalidTransition


class SessionState(StrEnum):
    CREATED = "created"
    READY = "ready"
    RUNNING = "running"
    AWAITING_RATING = "awaiting_rating"
    PAUSED = "paused"
    COMPLETED = "completed"


class TrialStatus(StrEnum):
    PENDING = "pending"
    RUNNING = "running"
    AWAITING_RATING = "awaiting_rating"
    RATED = "rated"
    INTERRUPTED = "interrupted"
    VOIDED = "voided"


class Action(StrEnum):
    START_TRIAL = "start_trial"
    END_TRIAL = "end_trial"
    INTERRUPT_TRIAL = "interrupt_trial"
    SUBMIT_RATING = "submit_rating"
    SUBMIT_ANSWERS = "submit_answers"
    PAUSE = "pause"
    RESUME = "resume"
    VOID_TRIAL = "void_trial"
    REPEAT_TRIAL = "repeat_trial"


S = SessionState
ALLOWED: Final[dict[Action, frozenset[SessionState]]] = {
    Action.START_TRIAL: frozenset({S.CREATED, S.READY}),
    Action.END_TRIAL: frozenset({S.RUNNING}),
    Action.INTERRUPT_TRIAL: frozenset({S.RUNNING}),
    Action.SUBMIT_RATING: frozenset({S.AWAITING_RATING}),
    Action.SUBMIT_ANSWERS: frozenset({S.AWAITING_RATING}),
    Action.PAUSE: frozenset({S.CREATED, S.READY, S.AWAITING_RATING}),
    Action.RESUME: frozenset({S.PAUSED}),
    Action.VOID_TRIAL: frozenset(
        {S.CREATED, S.READY, S.RUNNING, S.AWAITING_RATING, S.PAUSED, S.COMPLETED}
    ),
    Action.REPEAT_TRIAL: frozenset({S.CREATED, S.READY, S.RUNNING, S.AWAITING_RATING, S.PAUSED}),
}

#: Trial statuses a trial may be voided from. An interrupted trial is already out of the data.
VOIDABLE: Final = frozenset(
    {TrialStatus.PENDING, TrialStatus.RUNNING, TrialStatus.AWAITING_RATING, TrialStatus.RATED}
)
#: Trial statuses whose combination may be queued again with ``repeat_trial``.
REPEATABLE: Final = frozenset({TrialStatus.INTERRUPTED, TrialStatus.VOIDED})

#: Roles that may act on a session.
ACTORS: Final = frozenset({"experimenter", "participant", "system"})


def require(state: SessionState, action: Action, session_id: str) -> None:
    """Raise :class:`InvalidTransition` unless ``action`` is allowed in ``state``."""
    allowed = ALLOWED[action]
    if state not in allowed:
        accepted = ", ".join(sorted(s.value for s in allowed))
        raise InvalidTransition(
            f"session {session_id} is {state.value}: {action.value} is not allowed; it is "
            f"allowed only when the session is {accepted}"
        )


def require_actor(actor: str) -> None:
    if actor not in ACTORS:
        raise InvalidTransition(
            f"unknown actor role {actor!r}; accepted: {', '.join(sorted(ACTORS))}"
        )
