"""One action on one session inside its transaction: what :meth:`SessionService._act` hands out.

An :class:`Act` knows the session row, the actor, the clock and the session's design; it applies a
:class:`~backend.study.transitions.Outcome` (trial status, session state, audit entry) and links
a trial's trace (:class:`TraceHandoff`), all on the open transaction. It never commits.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy.typing as npt

from backend.store import records, repository
from backend.store.quality import parse_quality
from backend.store.repository import SessionRow, TrialRow
from backend.store.traces import TraceStore, validate_columns
from backend.study.design import ExperimentDesign
from backend.study.errors import IdempotencyConflict, InvalidTransition, StudyError
from backend.study.snapshots import AuditEntry, RatingReceipt, SessionView, TrialQuality
from backend.study.states import Action, SessionState, TrialStatus
from backend.study.transitions import Outcome, SessionFacts, TrialFacts, after_trial, decide

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class TraceHandoff:
    """A trace written (fsynced) before the transaction that ends its trial, or why not.

    Attributes:
        trial_id: the trial the file belongs to; None when nothing was written.
        path: the file, relative to the data folder; None when not written.
        rows: its row count.
        quality: the trial's checked link quality, if any.
        problem: why there is no trace (or no quality); None when all is stored.
    """

    trial_id: str | None = None
    path: str | None = None
    rows: int = 0
    quality: TrialQuality | None = None
    problem: str | None = None

    def with_quality(self, quality: TrialQuality) -> TraceHandoff:
        return replace(self, quality=quality)

    def with_quality_problem(self, problem: str) -> TraceHandoff:
        return replace(self, problem=f"the link quality was not recorded: {problem}")


def hand_off(
    traces: TraceStore,
    running: TrialRow | None,
    columns: Mapping[str, npt.ArrayLike] | None,
    quality: Mapping[str, float] | None,
) -> TraceHandoff:
    """Validate and write (fsynced) the trace of the ``running`` trial, before the transaction
    that ends it; say why not if that fails. Never raises for the trace: the trial must end
    either way (torque is already off, and the participant is waiting to rate)."""
    if columns is None:
        return TraceHandoff(problem="no trace was handed over with the end of the trial")
    if running is None or running.status is not TrialStatus.RUNNING:
        return TraceHandoff()  # the transition will refuse; nothing to write
    trial_id = running.trial_id
    try:
        arrays = validate_columns(trial_id, columns)
        path = traces.save(running.session_id, trial_id, arrays)
    except (StudyError, OSError, ValueError) as error:
        log.error("trace of trial %s not saved: %s", trial_id, error)
        return TraceHandoff(trial_id=trial_id, problem=f"the trace was not saved: {error}")
    handoff = TraceHandoff(trial_id=trial_id, path=path, rows=len(arrays["t"]))
    if quality is None:
        return handoff
    try:
        return handoff.with_quality(parse_quality(trial_id, quality))
    except (StudyError, TypeError, ValueError) as error:
        log.error("quality of trial %s not recorded: %s", trial_id, error)
        return handoff.with_quality_problem(str(error))


class Act:
    """The session being acted on, and the writes of the action (see module docstring)."""

    def __init__(
        self,
        connection: sqlite3.Connection,
        session: SessionRow,
        actor: str,
        now: Callable[[], str],
        design: ExperimentDesign,
    ) -> None:
        self.connection = connection
        self.session = session
        self.actor = actor
        self.now = now
        self.design = design
        self._view: SessionView | None = None
        #: Adaptive sessions (:mod:`backend.store.adaptive`): whether the chooser plans another
        #: trial once this action added (+1) or removed (−1) an answer. None: a planned list.
        self.more_planned: Callable[[int], bool] | None = None

    @property
    def session_view(self) -> SessionView:
        """The session as committed by this action (read under the service lock)."""
        if self._view is None:
            raise RuntimeError("the session view is read only after the commit, when asked for")
        return self._view

    def set_view(self, view: SessionView) -> None:
        self._view = view

    def facts(self, awaiting: str | None = None) -> SessionFacts:
        return SessionFacts(
            self.session.session_id, self.session.state, self.session.paused_from, awaiting
        )

    def others_pending(self, trial_id: str | None, answer_change: int = 0) -> bool:
        """Whether a pending trial other than ``trial_id`` remains, or (adaptive sessions) the
        chooser will plan one after this action changed the answers by ``answer_change``."""
        pending = repository.first_pending(
            self.connection, self.session.session_id, excluding=trial_id
        )
        if pending is not None:
            return True
        return self.more_planned is not None and self.more_planned(answer_change)

    def audit(
        self,
        action: str,
        before: Mapping[str, object],
        after: Mapping[str, object],
        trial_id: str | None = None,
        detail: str | None = None,
    ) -> None:
        records.insert_audit(
            self.connection,
            AuditEntry(
                entry_id=0,
                session_id=self.session.session_id,
                at=self.now(),
                actor=self.actor,
                action=action,
                trial_id=trial_id,
                before=dict(before),
                after=dict(after),
                detail=detail,
            ),
        )

    def set_state(self, state: SessionState, paused_from: SessionState | None) -> None:
        repository.set_state(
            self.connection, self.session.session_id, state, paused_from, self.now()
        )

    def apply(
        self,
        action: Action,
        outcome: Outcome,
        trial_id: str | None = None,
        extra: Mapping[str, object] | None = None,
        detail: str | None = None,
        **trial_fields: object,
    ) -> None:
        """Write ``outcome``: the trial's new status (with ``trial_fields``), the session's new
        state when it changed, and the audit entry (``extra`` added to its ``after``)."""
        if outcome.trial_status is not None and trial_id is not None:
            repository.set_trial(self.connection, trial_id, outcome.trial_status, **trial_fields)
        if (outcome.state, outcome.paused_from) != (self.session.state, self.session.paused_from):
            self.set_state(outcome.state, outcome.paused_from)
        self.audit(action, outcome.before, {**outcome.after, **(extra or {})}, trial_id, detail)

    def link(self, trial_id: str, handoff: TraceHandoff) -> dict[str, object]:
        """Link a written trace (and its quality) to ``trial_id``; returns what the audit entry
        says about it: ``trace`` = ``stored`` with ``trace_rows``, or ``missing``."""
        if handoff.path is None or handoff.trial_id != trial_id:
            missing: dict[str, object] = {"trace": "missing"}
            if handoff.problem is not None:
                missing["trace_problem"] = handoff.problem
            return missing
        records.insert_telemetry(self.connection, trial_id, handoff.path, handoff.rows, self.now())
        said: dict[str, object] = {"trace": "stored", "trace_rows": handoff.rows}
        if handoff.quality is not None:
            records.insert_quality(self.connection, trial_id, handoff.quality)
            said["degraded"] = handoff.quality.degraded
        if handoff.problem is not None:
            said["trace_problem"] = handoff.problem
        return said

    def start(self, trial: TrialRow | None) -> str:
        """Start the next pending ``trial``; returns its id."""
        facts = None if trial is None else TrialFacts(trial.trial_id, trial.status)
        outcome = decide(Action.START_TRIAL, self.facts(), facts)
        assert trial is not None  # decide refuses a start without a pending trial
        self.apply(Action.START_TRIAL, outcome, trial.trial_id, started_at=self.now())
        return trial.trial_id

    def end(self, trial: TrialRow | None, handoff: TraceHandoff) -> None:
        """End the running ``trial`` and link its trace in the same transaction."""
        facts = None if trial is None else TrialFacts(trial.trial_id, trial.status)
        outcome = decide(Action.END_TRIAL, self.facts(), facts)
        assert trial is not None
        extra = self.link(trial.trial_id, handoff)
        self.apply(
            Action.END_TRIAL, outcome, trial.trial_id, extra, handoff.problem, ended_at=self.now()
        )

    def void(self, trial: TrialRow, reason: str, handoff: TraceHandoff | None) -> None:
        """Void ``trial``; a running one ends at once, with its trace linked."""
        outcome = decide(
            Action.VOID_TRIAL,
            self.facts(),
            TrialFacts(trial.trial_id, trial.status),
            others_pending=self.others_pending(
                trial.trial_id, -1 if trial.status is TrialStatus.RATED else 0
            ),
        )
        fields: dict[str, object] = {"reason": reason}
        extra: dict[str, object] = {}
        if trial.status is TrialStatus.RUNNING:
            fields["ended_at"] = self.now()
            extra = self.link(trial.trial_id, handoff or TraceHandoff())
        self.apply(Action.VOID_TRIAL, outcome, trial.trial_id, extra, reason, **fields)

    def interrupt(
        self,
        trial: TrialRow | None,
        reason: str,
        ended_at: str | None,
        handoff: TraceHandoff | None = None,
    ) -> None:
        """Cut the running ``trial`` and queue a new attempt by the experiment's policy."""
        facts = None if trial is None else TrialFacts(trial.trial_id, trial.status)
        outcome = decide(Action.INTERRUPT_TRIAL, self.facts(), facts)
        assert trial is not None and trial.status is TrialStatus.RUNNING
        policy = self.design.spec.protocol.interrupted
        attempt = repository.queue_attempt(
            self.connection, trial, "append" if policy == "append" else "next"
        )
        extra: dict[str, object] = {"requeued_as": attempt, "policy": policy}
        extra.update(self.link(trial.trial_id, handoff or TraceHandoff()))
        self.apply(
            Action.INTERRUPT_TRIAL,
            outcome,
            trial.trial_id,
            extra=extra,
            detail=reason,
            ended_at=ended_at,
            reason=reason,
        )

    def repeat(self, trial: TrialRow, reason: str) -> None:
        """Queue ``trial``'s combination next, replacing its pending re-queued attempts."""
        outcome = decide(
            Action.REPEAT_TRIAL, self.facts(), TrialFacts(trial.trial_id, trial.status)
        )
        attempts = repository.attempts_of(self.connection, trial.trial_id)
        done = [a for a in attempts if a.status is not TrialStatus.PENDING]
        if done:
            raise InvalidTransition(
                f"trial {trial.trial_id} was already repeated as {done[0].trial_id} "
                f"({done[0].status.value}); repeat that one instead if it was cut"
            )
        for attempt in attempts:
            repository.delete_trial(self.connection, attempt.trial_id)
        new_id = repository.queue_attempt(self.connection, trial, "next")
        self.audit(
            Action.REPEAT_TRIAL,
            {**outcome.before, "pending_attempts": [a.trial_id for a in attempts]},
            {**outcome.after, "queued_next": new_id},
            trial_id=trial.trial_id,
            detail=reason,
        )

    def rate(self, trial: TrialRow, value: float, key: str) -> RatingReceipt:
        """Store the rating of the trial awaiting it (on the design's scale)."""
        session_id = self.session.session_id
        awaiting = repository.open_trial(self.connection, session_id)
        outcome = decide(
            Action.SUBMIT_RATING,
            self.facts(awaiting=None if awaiting is None else awaiting.trial_id),
            TrialFacts(trial.trial_id, trial.status),
            others_pending=self.others_pending(trial.trial_id, 1),
        )
        rating = self.design.scale.validate(value)
        now = self.now()
        rating_id = records.insert_rating(
            self.connection, session_id, trial.trial_id, rating, key, self.actor, now
        )
        self.apply(Action.SUBMIT_RATING, outcome, trial.trial_id, extra={"rating": rating})
        return RatingReceipt(
            rating_id=rating_id,
            session_id=session_id,
            trial_id=trial.trial_id,
            value=rating,
            idempotency_key=key,
            recorded_at=now,
            replayed=False,
            session_state=outcome.state,
        )

    def replay(self, previous: records.RatingRow, trial_id: str, value: float) -> RatingReceipt:
        """The original receipt of a retried submission; a different one under the same key
        is a conflict, whose message does not say what the key was used for (that may be
        another session's trial and value)."""
        try:
            same_value = self.design.scale.validate(value) == previous.value
        except StudyError:
            same_value = False
        same_trial = (previous.session_id, previous.trial_id) == (self.session.session_id, trial_id)
        if not (same_trial and same_value):
            raise IdempotencyConflict(
                f"idempotency key {previous.idempotency_key!r} was already used for a different "
                "rating submission; use a new key for each new submission (a retry must repeat "
                "the session, trial and value exactly)"
            )
        return RatingReceipt(
            rating_id=previous.rating_id,
            session_id=previous.session_id,
            trial_id=trial_id,
            value=previous.value,
            idempotency_key=previous.idempotency_key,
            recorded_at=previous.recorded_at,
            replayed=True,
            session_state=self.session.state,
        )

    def recover(self, reason: str, traces: TraceStore) -> None:
        """After a crash: interrupt the trial left running (its end time unknown), keeping a
        trace file that was written before the crash; or, with no running trial, put the
        running session back to ready / completed."""
        trial = repository.open_trial(self.connection, self.session.session_id)
        if trial is not None and trial.status is TrialStatus.RUNNING:
            written = traces.written(trial.session_id, trial.trial_id)
            handoff = TraceHandoff(problem="the server stopped before the trace was saved")
            if written is not None:
                handoff = TraceHandoff(trial.trial_id, path=written[0], rows=written[1])
            self.interrupt(trial, reason, ended_at=None, handoff=handoff)
            return
        state = after_trial(self.others_pending(None))
        self.set_state(state, None)
        self.audit(
            "recover",
            {"state": self.session.state},
            {"state": state},
            detail="running session without a running trial",
        )
