"""The session service: the study protocol on top of the durable store.

Thread-safe: every method that changes a session runs in one "act on a session" context
(:meth:`SessionService._act`): the actor is checked, the service lock taken, one
``BEGIN IMMEDIATE … COMMIT`` transaction opened (also safe against a second process on the same
file) and the audit entries written in it. The state machine itself is the pure
:func:`backend.study.transitions.decide`; SQL is in :mod:`backend.store.repository`, trace files
in :mod:`backend.store.traces`. A method returns only after its transaction has committed, so an
acknowledged rating is on disk. On construction the schema is migrated and sessions are
recovered: a trial that was running when the process died is marked interrupted and re-queued
by the experiment's policy.

A trial's trace can be handed to the call that ends it (``end_trial``, ``interrupt_trial``,
``void_trial``): the file is written and fsynced before the transaction that ends the trial, and
linked in that same transaction, so a trial never counts as ended while its trace is still in
memory. A trace that cannot be saved leaves the trial ``trace_missing``, with the reason in the
audit log.
"""

from __future__ import annotations

import logging
import secrets
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path

import numpy.typing as npt

from backend.store import adaptive, answers, assemble, records, repository, threshold
from backend.store.acting import Act
from backend.store.database import write_transaction
from backend.store.repository import SessionRow, TrialRow
from backend.store.service_adaptive import AdaptiveService
from backend.store.service_core import RECOVERY_REASON, utc_now
from backend.store.service_files import FilesService
from backend.store.service_threshold import ThresholdService
from backend.store.service_training import TrainingService
from backend.study import inputs
from backend.study.adaptive.lab import (
    DEFAULT_LIMITS,
    AdaptiveDesign,
    adaptive_design,
)
from backend.study.adaptive.lab_threshold import ThresholdDesign
from backend.study.adaptive.schema import DeviceLimits
from backend.study.design import ExperimentDesign
from backend.study.scoring import with_mode
from backend.study.snapshots import (
    ExperimentSummary,
    Note,
    RatingReceipt,
    SessionView,
    TrialView,
)
from backend.study.states import Action, SessionState, require_actor
from backend.study.transitions import decide
from backend.study.trials import build_trial_list

log = logging.getLogger(__name__)

Columns = Mapping[str, npt.ArrayLike]
Quality = Mapping[str, float]


class SessionService(AdaptiveService, ThresholdService, TrainingService, FilesService):
    """Sessions of rating experiments, stored in SQLite at ``db_path``.

    Args:
        db_path: the database file; its folder also holds ``traces/`` (telemetry .npz files).
        experiments_dir: the folder of experiment definitions (``*.toml``).
        clock: returns the current time (UTC); injectable for tests.
        recover: mark trials left running by a dead process as interrupted, and choose the
            next trial of adaptive sessions whose chooser had not run yet. Only the process
            that runs sessions may do this; a reader beside a live server (``crepitus export``)
            passes False so it does not cut a trial in progress.
        adaptive_limits: what adaptive designs (``kind`` optimize or threshold) are checked against:
            the device's torque limit, control period and damping (passivity bound).
        plan_in_background: choose an adaptive session's next trial on a worker thread after
            the answer's commit, so the rating is acknowledged without waiting for the chooser
            (the server); False: before ``submit_rating`` returns (deterministic, for tests).
            Either way ``start_trial`` plans first if the trial is not there yet.
    """

    def __init__(
        self,
        db_path: Path,
        experiments_dir: Path,
        clock: Callable[[], datetime] = utc_now,
        recover: bool = True,
        adaptive_limits: DeviceLimits = DEFAULT_LIMITS,
        plan_in_background: bool = False,
    ) -> None:
        super().__init__(db_path, experiments_dir, clock, adaptive_limits, plan_in_background)
        if recover:
            self._recover()
            for session_id in self._open_adaptive_sessions():
                self.plan_next(session_id)

    # ----------------------------------------------------------------- experiments

    def list_experiments(self) -> list[ExperimentSummary]:
        """Valid experiment files, by name. Invalid files are reported by
        :meth:`experiment_errors`."""
        designs, _ = self._all_designs()
        return [assemble.experiment_summary(designs[name]) for name in sorted(designs)]

    def experiment_errors(self) -> dict[str, str]:
        """Invalid experiment files and why, by file path."""
        return self._all_designs()[1]

    # ----------------------------------------------------------------- sessions

    def create_session(
        self,
        experiment: str,
        participant: str,
        actor: str,
        seed: int | None = None,
        mode: str | None = None,
    ) -> SessionView:
        """A new session of ``experiment`` for a pseudonymous ``participant`` code (a trainee's
        code persists across sessions); a case set may run in another ``mode`` (practice,
        exam) than its file's, kept in the session's stored design.

        The seed is drawn at random unless given; the full trial list is stored at once, so the
        order survives any restart. An adaptive session stores its first trial only (the list
        grows after each answer, :mod:`backend.store.adaptive`); its seed is the design's unless
        given.

        Raises:
            InvalidInput: a bad participant code (field ``participant``) or seed.
        """
        require_actor(actor)
        code = inputs.participant_code(participant)
        chosen = inputs.seed(seed)
        design = with_mode(self._load_design(experiment), mode)
        session_id = "s" + secrets.token_hex(6)
        design, chosen_seed, trials = _planned(design, session_id, chosen)
        now = self._now()
        row = SessionRow(
            session_id, code, design.name, design.version, design.to_json(), chosen_seed,
            SessionState.CREATED, None, now, now,
        )  # fmt: skip
        with self._lock:
            with write_transaction(self._connection):
                repository.insert_session(self._connection, row)
                repository.insert_trials(self._connection, trials)
                if isinstance(design, AdaptiveDesign):
                    adaptive.write(self._connection, session_id, adaptive.start_state(design), now)
                if isinstance(design, ThresholdDesign):
                    threshold.start_session(self._connection, session_id, design, trials[0], now)
                act = Act(self._connection, row, actor, self._now, design)
                act.audit("create_session", {}, {
                    "state": SessionState.CREATED, "participant": code,
                    "experiment": design.name, "experiment_version": design.version,
                    "seed": chosen_seed, "trials": design.trial_count,
                })  # fmt: skip
                self._designs[session_id] = design
            return self._view(session_id)

    def get_session(self, session_id: str) -> SessionView:
        with self._lock:
            return self._view(session_id)

    def list_sessions(self) -> list[SessionView]:
        with self._lock:
            return [self._view(sid) for sid in repository.session_ids(self._connection)]

    # ----------------------------------------------------------------- trials

    def start_trial(self, session_id: str, actor: str) -> TrialView:
        """Start the next pending trial; its ``params`` go to the controller."""
        self.plan_next(session_id)  # adaptive: if its chooser has not run yet (a no-op if so)
        with self._act(session_id, actor) as act:
            trial_id = act.start(repository.first_pending(self._connection, session_id))
        return next(t for t in act.session_view.trials if t.trial_id == trial_id)

    def end_trial(
        self,
        session_id: str,
        actor: str,
        trace: Columns | None = None,
        quality: Quality | None = None,
    ) -> SessionView:
        """End the running trial (at its time or early); the session then awaits a rating.

        Args:
            trace: the trial's full-rate columns (see :meth:`save_telemetry`); written and
                fsynced before the trial counts as ended, and linked in the same transaction.
                None: the trial is ``trace_missing`` unless a trace is saved later.
            quality: the trial's link quality (see :meth:`save_telemetry`).
        """
        handoff = self._hand_off(session_id, trace, quality)
        with self._act(session_id, actor) as act:
            act.end(repository.open_trial(self._connection, session_id), handoff)
        return act.session_view

    def interrupt_trial(
        self,
        session_id: str,
        reason: str,
        actor: str,
        trace: Columns | None = None,
        quality: Quality | None = None,
    ) -> SessionView:
        """Cut the running trial (fault, e-stop, experimenter); it is re-queued at the end of its
        set or repeated next, as the experiment's ``interrupted`` policy says. ``trace`` and
        ``quality`` as in :meth:`end_trial`."""
        why = inputs.text(reason, "reason", "the interruption reason")
        handoff = self._hand_off(session_id, trace, quality)
        with self._act(session_id, actor) as act:
            trial = repository.open_trial(self._connection, session_id)
            act.interrupt(trial, why, ended_at=act.now(), handoff=handoff)
        return act.session_view

    def repeat_trial(self, session_id: str, trial_id: str, reason: str, actor: str) -> SessionView:
        """Queue an interrupted or voided trial's combination to run next.

        If a pending re-queued attempt of it exists (``append`` policy), that attempt is moved
        forward instead of adding another.
        """
        why = inputs.text(reason, "reason", "the repeat reason")
        with self._act(session_id, actor) as act:
            act.repeat(repository.trial(self._connection, session_id, trial_id), why)
        return act.session_view

    def void_trial(
        self,
        session_id: str,
        trial_id: str,
        reason: str,
        actor: str,
        trace: Columns | None = None,
        quality: Quality | None = None,
    ) -> SessionView:
        """Exclude a trial from the data, with a reason. A voided running trial ends at once
        (its ``trace`` and ``quality`` as in :meth:`end_trial`); a voided pending trial is
        skipped. The trial's rating, if any, is kept but not counted."""
        why = inputs.text(reason, "reason", "the void reason")
        handoff = self._hand_off(session_id, trace, quality) if trace is not None else None
        with self._act(session_id, actor) as act:
            act.void(repository.trial(self._connection, session_id, trial_id), why, handoff)
            if adaptive.is_adaptive(act.design):
                adaptive.refresh(act)
        if self.plan_next(session_id) is not None:
            return self.get_session(session_id)
        return act.session_view

    def pause(self, session_id: str, actor: str, reason: str | None = None) -> SessionView:
        """Pause between trials (or while a rating is awaited); not while a trial runs."""
        why = None if reason is None else inputs.text(reason, "reason", "the pause reason")
        with self._act(session_id, actor) as act:
            act.apply(Action.PAUSE, decide(Action.PAUSE, act.facts()), detail=why)
        return act.session_view

    def resume(self, session_id: str, actor: str) -> SessionView:
        """Return to the state the session was paused from."""
        with self._act(session_id, actor) as act:
            act.apply(Action.RESUME, decide(Action.RESUME, act.facts()))
        return act.session_view

    def add_note(self, session_id: str, trial_id: str | None, text: str, actor: str) -> Note:
        """Attach a note to a trial (or to the session when ``trial_id`` is None)."""
        body = inputs.text(text, "text", "the note")
        with self._act(session_id, actor, view=False) as act:
            if trial_id is not None:
                repository.trial(self._connection, session_id, trial_id)
            note = records.insert_note(
                self._connection, session_id, trial_id, body, actor, act.now()
            )
            act.audit("add_note", {}, {"note_id": note.note_id}, trial_id=trial_id, detail=body)
        return note

    # ----------------------------------------------------------------- ratings

    def submit_rating(
        self, session_id: str, trial_id: str, value: float, idempotency_key: str, actor: str
    ) -> RatingReceipt:
        """Record the rating of the trial awaiting it; returns after the COMMIT.

        A retry with the same ``idempotency_key`` and the same submission returns the original
        receipt (``replayed=True``) and stores nothing; the same key with a different session,
        trial or value raises :class:`IdempotencyConflict`, without saying what the key was
        used for (that may be another session's trial and value).
        """
        key = inputs.idempotency_key(idempotency_key)
        with self._act(session_id, actor, view=False) as act:
            answers.require_rating(act)
            previous = records.rating_by_key(self._connection, key)
            if previous is not None:
                return act.replay(previous, trial_id, value)
            receipt = act.rate(repository.trial(self._connection, session_id, trial_id), value, key)
            chooses = adaptive.is_adaptive(act.design)
            if chooses:
                adaptive.refresh(act)  # the chooser state commits with the answer
        if chooses:  # after the commit: the next trial of an adaptive session
            if self._planner is None:
                self.plan_next(session_id)
            else:
                self._planner.submit(self._plan_logged, session_id)
        return receipt


def _planned(
    design: ExperimentDesign, session_id: str, seed: int | None
) -> tuple[ExperimentDesign, int, list[TrialRow]]:
    """A new session's design, seed and stored trials: the whole trial list of a grid design
    (seed drawn at random unless given); the first trial of an adaptive one, whose seed is the
    design's unless given (its list grows after each answer)."""
    if isinstance(design, ThresholdDesign):
        return threshold.planned(design, session_id, seed)
    if isinstance(design, AdaptiveDesign):
        chosen = design.adaptive.seed if seed is None else seed
        spec = design.adaptive.model_copy(update={"seed": chosen})
        adaptive_one = adaptive_design(spec, design.source)
        return adaptive_one, chosen, [adaptive.first_trial(session_id, adaptive_one)]
    chosen = secrets.randbits(32) if seed is None else seed
    return design, chosen, repository.planned_rows(session_id, build_trial_list(design, chosen))


__all__ = ["RECOVERY_REASON", "SessionService"]
