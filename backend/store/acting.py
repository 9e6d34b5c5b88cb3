"""One action on one session inside its transaction: what :meth:`SessionService._act` hands out.

An :class:`Act` knows the session row, the actor, the clock and the session's design; it applies a
:class:`~backend.study.transitions.Outcome` (trial status, session state, audit entry) and links
a trial's trace (:class:`TraceHandoff`), all on the open transaction. It never commits.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

from backend.store import repository
from backend.store.repository import SessionRow, TrialRow
from backend.study.design import ExperimentDesign
from backend.study.snapshots import AuditEntry, SessionView, TrialQuality
from backend.study.states import Action, SessionState, TrialStatus
from backend.study.transitions import Outcome, SessionFacts, TrialFacts, decide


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

    def others_pending(self, trial_id: str | None) -> bool:
        """Whether a pending trial other than ``trial_id`` remains."""
        return (
            repository.first_pending(self.connection, self.session.session_id, excluding=trial_id)
            is not None
        )

    def audit(
        self,
        action: str,
        before: Mapping[str, object],
        after: Mapping[str, object],
        trial_id: str | None = None,
        detail: str | None = None,
    ) -> None:
        repository.insert_audit(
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
        repository.insert_telemetry(
            self.connection, trial_id, handoff.path, handoff.rows, self.now()
        )
        said: dict[str, object] = {"trace": "stored", "trace_rows": handoff.rows}
        if handoff.quality is not None:
            repository.insert_quality(self.connection, trial_id, handoff.quality)
            said["degraded"] = handoff.quality.degraded
        if handoff.problem is not None:
            said["trace_problem"] = handoff.problem
        return said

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
