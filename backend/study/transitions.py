"""The session state machine as a pure function: (action, session, trial) → outcome.

:func:`decide` reads no database and no clock. Given what an action acts on (the session's state,
the trial's status, whether other trials are still pending) it returns the session's new state,
the trial's new status and the audit record's ``before`` / ``after``, or raises
:class:`InvalidTransition` with what the state allows. The store applies the outcome in one
transaction (:mod:`backend.store.service`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Final

from backend.study.errors import InvalidTransition
from backend.study.states import (
    REPEATABLE,
    VOIDABLE,
    Action,
    SessionState,
    TrialStatus,
    require,
)

S = SessionState
T = TrialStatus


@dataclass(frozen=True, slots=True)
class SessionFacts:
    """What an action needs to know about the session.

    Attributes:
        awaiting_trial: the trial running or awaiting a rating, if any (named in refusals).
    """

    session_id: str
    state: SessionState
    paused_from: SessionState | None = None
    awaiting_trial: str | None = None


@dataclass(frozen=True, slots=True)
class TrialFacts:
    trial_id: str
    status: TrialStatus


@dataclass(frozen=True, slots=True)
class Outcome:
    """The result of an allowed action.

    Attributes:
        state / paused_from: the session afterwards (``paused_from`` only while paused).
        trial_status: the acted-on trial's new status; None when it does not change.
        before / after: the audit record's snapshots (JSON-able).
    """

    state: SessionState
    paused_from: SessionState | None
    trial_status: TrialStatus | None
    before: Mapping[str, object] = field(default_factory=dict)
    after: Mapping[str, object] = field(default_factory=dict)


def after_trial(others_pending: bool) -> SessionState:
    """READY while trials are pending, else COMPLETED."""
    return S.READY if others_pending else S.COMPLETED


def decide(
    action: Action,
    session: SessionFacts,
    trial: TrialFacts | None = None,
    *,
    others_pending: bool = True,
) -> Outcome:
    """The outcome of ``action`` on ``session`` (and ``trial``, for trial actions).

    Args:
        action: what is asked.
        session: the session as it is now.
        trial: the trial acted on: the next pending trial (start), the open trial (end,
            interrupt), the rated one (submit_rating), the named one (void, repeat).
        others_pending: whether any pending trial other than ``trial`` remains (decides READY
            versus COMPLETED).

    Raises:
        InvalidTransition: the session's state or the trial's status does not allow it.
    """
    require(session.state, action, session.session_id)
    return _RULES[action](session, trial, others_pending)


def _trial_move(
    session: SessionFacts, trial: TrialFacts, state: SessionState, status: TrialStatus
) -> Outcome:
    return Outcome(
        state=state,
        paused_from=None,
        trial_status=status,
        before={"state": session.state, "trial_status": trial.status},
        after={"state": state, "trial_status": status},
    )


def _start(session: SessionFacts, trial: TrialFacts | None, _: bool) -> Outcome:
    if trial is None or trial.status is not T.PENDING:
        raise InvalidTransition(f"session {session.session_id} has no pending trial to start")
    return _trial_move(session, trial, S.RUNNING, T.RUNNING)


def _end(session: SessionFacts, trial: TrialFacts | None, _: bool) -> Outcome:
    if trial is None or trial.status is not T.RUNNING:
        raise InvalidTransition(f"session {session.session_id} has no running trial to end")
    return _trial_move(session, trial, S.AWAITING_RATING, T.AWAITING_RATING)


def _interrupt(session: SessionFacts, trial: TrialFacts | None, _: bool) -> Outcome:
    if trial is None or trial.status is not T.RUNNING:
        raise InvalidTransition(f"session {session.session_id} has no running trial to interrupt")
    return _trial_move(session, trial, S.READY, T.INTERRUPTED)


def _rate(session: SessionFacts, trial: TrialFacts | None, others_pending: bool) -> Outcome:
    if trial is None or trial.status is not T.AWAITING_RATING:
        name = "the trial" if trial is None else f"trial {trial.trial_id}"
        status = "unknown" if trial is None else trial.status.value
        raise InvalidTransition(
            f"{name} is {status}, not awaiting a rating; the trial awaiting one is "
            f"{session.awaiting_trial or 'none'}"
        )
    return _trial_move(session, trial, after_trial(others_pending), T.RATED)


def _pause(session: SessionFacts, _: TrialFacts | None, __: bool) -> Outcome:
    return Outcome(
        state=S.PAUSED,
        paused_from=session.state,
        trial_status=None,
        before={"state": session.state},
        after={"state": S.PAUSED, "paused_from": session.state},
    )


def _resume(session: SessionFacts, _: TrialFacts | None, __: bool) -> Outcome:
    target = session.paused_from or S.READY
    return Outcome(target, None, None, {"state": session.state}, {"state": target})


def _void(session: SessionFacts, trial: TrialFacts | None, others_pending: bool) -> Outcome:
    trial = _named(trial, VOIDABLE, ", ", "voided")
    state, paused_from = session.state, session.paused_from
    then = after_trial(others_pending)
    if trial.status in (T.RUNNING, T.AWAITING_RATING):
        # the open trial ends: the session moves on (or will, when it resumes)
        if state is S.PAUSED:
            paused_from = then
        else:
            state = then
    elif state in (S.CREATED, S.READY):
        state = then  # a skipped pending trial may have been the last one
    elif state is S.PAUSED and paused_from in (S.CREATED, S.READY):
        paused_from = then
    return Outcome(
        state=state,
        paused_from=paused_from if state is S.PAUSED else None,
        trial_status=T.VOIDED,
        before={"state": session.state, "trial_status": trial.status},
        after={"state": state, "trial_status": T.VOIDED},
    )


def _repeat(session: SessionFacts, trial: TrialFacts | None, _: bool) -> Outcome:
    _named(trial, REPEATABLE, " or ", "repeated")
    return Outcome(
        session.state, session.paused_from, None, {"state": session.state}, {"state": session.state}
    )


def _named(
    trial: TrialFacts | None, allowed: frozenset[TrialStatus], joiner: str, verb: str
) -> TrialFacts:
    if trial is None:
        raise InvalidTransition(f"a trial must be named to be {verb}")
    if trial.status not in allowed:
        raise InvalidTransition(
            f"trial {trial.trial_id} is {trial.status.value}; only "
            f"{joiner.join(sorted(allowed))} trials can be {verb}"
        )
    return trial


_Rule = Callable[[SessionFacts, TrialFacts | None, bool], Outcome]
_RULES: Final[dict[Action, _Rule]] = {
    Action.START_TRIAL: _start,
    Action.END_TRIAL: _end,
    Action.INTERRUPT_TRIAL: _interrupt,
    Action.SUBMIT_RATING: _rate,
    Action.SUBMIT_ANSWERS: _rate,  # a trial's answers (training mode) end it as a rating does
    Action.PAUSE: _pause,
    Action.RESUME: _resume,
    Action.VOID_TRIAL: _void,
    Action.REPEAT_TRIAL: _repeat,
}
