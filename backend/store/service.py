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
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import numpy.typing as npt

from backend.store import adaptive, answers, assemble, records, repository
from backend.store.acting import Act, TraceHandoff, hand_off
from backend.store.answer_rows import export_answers
from backend.store.database import connect, write_transaction
from backend.store.export import export_ratings, trace_export_name
from backend.store.migrations import migrate
from backend.store.quality import parse_quality
from backend.store.repository import SessionRow
from backend.store.rows import export_rows
from backend.store.traces import TraceStore, validate_columns
from backend.study import inputs
from backend.study.adaptive.lab import (
    DEFAULT_LIMITS,
    AdaptiveDesign,
    adaptive_design,
    design_from_json,
    load_all_designs,
)
from backend.study.adaptive.schema import DeviceLimits
from backend.study.design import ExperimentDesign
from backend.study.errors import NotFound
from backend.study.scoring import with_mode
from backend.study.snapshots import (
    AuditEntry,
    ExperimentSummary,
    Note,
    RatingReceipt,
    SessionView,
    TrialView,
)
from backend.study.states import Action, SessionState, require_actor
from backend.study.transitions import decide
from backend.study.trials import build_trial_list

RECOVERY_REASON = "the server stopped while the trial was running (recovered at restart)"

log = logging.getLogger(__name__)

Columns = Mapping[str, npt.ArrayLike]
Quality = Mapping[str, float]


def _utc_now() -> datetime:
    return datetime.now(UTC)


class SessionService:
    """Sessions of rating experiments, stored in SQLite at ``db_path``.

    Args:
        db_path: the database file; its folder also holds ``traces/`` (telemetry .npz files).
        experiments_dir: the folder of experiment definitions (``*.toml``).
        clock: returns the current time (UTC); injectable for tests.
        recover: mark trials left running by a dead process as interrupted, and choose the
            next trial of adaptive sessions whose chooser had not run yet. Only the process
            that runs sessions may do this; a reader beside a live server (``crepitus export``)
            passes False so it does not cut a trial in progress.
        adaptive_limits: what adaptive designs (``experiments/adaptive/``) are checked against:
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
        clock: Callable[[], datetime] = _utc_now,
        recover: bool = True,
        adaptive_limits: DeviceLimits = DEFAULT_LIMITS,
        plan_in_background: bool = False,
    ) -> None:
        self._db_path = Path(db_path)
        self._traces = TraceStore(self._db_path.parent)
        self._experiments_dir = Path(experiments_dir)
        self._clock = clock
        self._lock = threading.RLock()
        self._designs: dict[str, ExperimentDesign] = {}
        self._adaptive_limits = adaptive_limits
        self._planner = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="adaptive-plan")
            if plan_in_background
            else None
        )
        self._connection = connect(self._db_path)
        migrate(self._connection)
        if recover:
            self._recover()
            for session_id in self._open_adaptive_sessions():
                self.plan_next(session_id)

    @property
    def db_path(self) -> Path:
        return self._db_path

    def close(self) -> None:
        if self._planner is not None:
            self._planner.shutdown(wait=True)  # a choice in progress finishes first
        with self._lock:
            self._connection.close()

    # ----------------------------------------------------------------- internals

    def _now(self) -> str:
        return (
            self._clock().astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")
        )

    def _design_of(self, session: SessionRow) -> ExperimentDesign:
        design = self._designs.get(session.session_id)
        if design is None:
            design = design_from_json(
                session.design_json, f"session {session.session_id} (stored design)"
            )
            self._designs[session.session_id] = design
        return design

    @contextmanager
    def _act(self, session_id: str, actor: str, view: bool = True) -> Iterator[Act]:
        """Act on one session: check the actor, take the lock, open the transaction, and
        hand out the session with its audit writer. With ``view``, ``act.session_view`` is the
        session as committed, read before any other writer can change it."""
        require_actor(actor)
        with self._lock:
            with write_transaction(self._connection):
                session = repository.session(self._connection, session_id)
                act = Act(self._connection, session, actor, self._now, self._design_of(session))
                if adaptive.is_adaptive(act.design):
                    act.more_planned = adaptive.more_planned(self._connection, session_id)
                yield act
            if view:
                act.set_view(self._view(session_id))

    def _hand_off(
        self, session_id: str, columns: Columns | None, quality: Quality | None
    ) -> TraceHandoff:
        with self._lock:
            running = repository.open_trial(self._connection, session_id)
        return hand_off(self._traces, running, columns, quality)

    def _view(self, session_id: str) -> SessionView:
        session = repository.session(self._connection, session_id)
        return assemble.session_view(self._connection, session, self._design_of(session))

    def _recover(self) -> None:
        with self._lock, write_transaction(self._connection):
            for session in repository.sessions_in(self._connection, SessionState.RUNNING):
                act = Act(self._connection, session, "system", self._now, self._design_of(session))
                act.recover(RECOVERY_REASON, self._traces)

    def _all_designs(self) -> tuple[dict[str, ExperimentDesign], dict[str, str]]:
        return load_all_designs(self._experiments_dir, self._adaptive_limits)

    def _open_adaptive_sessions(self) -> list[str]:
        with self._lock:
            return adaptive.sessions_to_plan(self._connection)

    def _load_design(self, name: str) -> ExperimentDesign:
        designs, errors = self._all_designs()
        if name in designs:
            return designs[name]
        problems = "".join(f"; {message}" for message in errors.values())
        raise NotFound(
            f"no valid experiment named {name!r} in {self._experiments_dir}; available: "
            f"{', '.join(sorted(designs)) or 'none'}{problems}"
        )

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
        if isinstance(design, AdaptiveDesign):
            chosen_seed = design.adaptive.seed if chosen is None else chosen
            spec = design.adaptive.model_copy(update={"seed": chosen_seed})
            design = adaptive_design(spec, design.source)
            trials = [adaptive.first_trial(session_id, design)]
        else:
            chosen_seed = secrets.randbits(32) if chosen is None else chosen
            trials = repository.planned_rows(session_id, build_trial_list(design, chosen_seed))
        now = self._now()
        row = SessionRow(
            session_id, code, design.name, design.version, design.to_json(), chosen_seed,
            SessionState.CREATED, None, now, now,
        )
        with self._lock:
            with write_transaction(self._connection):
                repository.insert_session(self._connection, row)
                repository.insert_trials(self._connection, trials)
                if isinstance(design, AdaptiveDesign):
                    adaptive.write(self._connection, session_id, adaptive.start_state(design), now)
                act = Act(self._connection, row, actor, self._now, design)
                act.audit("create_session", {}, {
                    "state": SessionState.CREATED, "participant": code,
                    "experiment": design.name, "experiment_version": design.version,
                    "seed": chosen_seed, "trials": design.trial_count,
                })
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

    def _plan_logged(self, session_id: str) -> None:
        try:
            self.plan_next(session_id)
        except Exception:  # the next start_trial (or restart) chooses again
            log.exception("choosing the next trial of session %s failed", session_id)

    # ----------------------------------------------------------------- adaptive sessions

    def plan_next(self, session_id: str) -> str | None:
        """Choose and append the next trial of an adaptive session that waits for one; returns
        its id (None: a grid session, a trial already planned, or the stopping rule ended the
        session). The chooser runs outside the service lock; the trial is appended in its own
        transaction, only if the answers did not change meanwhile. Idempotent."""
        for _ in range(3):  # the answers changed while the chooser ran: choose again
            with self._lock:
                session = repository.session(self._connection, session_id)
                if not adaptive.is_adaptive(self._design_of(session)):
                    return None
                row = adaptive.needs_plan(self._connection, session)
            if row is None:
                return None
            choice = adaptive.choose(row, session.participant)
            with self._act(session_id, "system", view=False) as act:
                planned = adaptive.apply(act, choice)
            if planned is not None or choice.stimulus is None:
                return planned
        return None

    def adaptive_state(self, session_id: str) -> tuple[AdaptiveDesign, adaptive.ChooserRow]:
        """An adaptive session's design and its persisted chooser state.

        Raises:
            NotFound: no such session, or it is not an adaptive session.
        """
        with self._lock:
            session = repository.session(self._connection, session_id)
            design = self._design_of(session)
            row = adaptive.read(self._connection, session_id)
        if not isinstance(design, AdaptiveDesign) or row is None:
            raise NotFound(
                f"session {session_id} runs the grid design {session.experiment!r}, not an "
                "adaptive one; adaptive designs are in experiments/adaptive/"
            )
        return design, row

    def submit_answers(
        self,
        session_id: str,
        trial_id: str,
        given: Mapping[str, object],
        idempotency_key: str,
        actor: str,
    ) -> answers.AnswersReceipt:
        """Record the answers to the questions of the trial awaiting them (training mode);
        returns after the COMMIT. Retries as :meth:`submit_rating` (see
        :mod:`backend.store.answers`)."""
        key = inputs.idempotency_key(idempotency_key)
        with self._act(session_id, actor, view=False) as act:
            return answers.submit(act, trial_id, given, key)

    def feel_again(self, session_id: str, trial_id: str, actor: str) -> str:
        """Queue an answered practice case to be felt again next, its truth shown; returns the
        new trial's id (:func:`backend.store.answers.again`)."""
        with self._act(session_id, actor, view=False) as act:
            return answers.again(act, trial_id)

    def session_answers(self, session_id: str) -> dict[str, dict[str, answers.AnswerRow]]:
        """The session's answers by trial id, then question id."""
        with self._lock:
            repository.session(self._connection, session_id)
            return answers.by_trial(self._connection, session_id)

    def design_of(self, session_id: str) -> ExperimentDesign:
        """The design stored with the session (its questions, cases and mode)."""
        with self._lock:
            return self._design_of(repository.session(self._connection, session_id))

    # ----------------------------------------------------------------- telemetry

    def save_telemetry(
        self, trial_id: str, columns: Columns, quality: Quality | None = None
    ) -> None:
        """Store a trial's full-rate trace as ``traces/<session>/<trial>.npz`` and its link
        quality, for a trial that ended without them. The file is written without holding the
        service lock, so ratings are not delayed; only the linking row is.

        Args:
            columns: ``t, phi, phi_dot, theta, torque, command, phase, flags`` and any further
                numeric columns (e.g. ``torque_commanded``), 1-D and equally long.
            quality: ``ticks, new_sample_fraction, longest_gap_ms, bad_frames, crc_errors,
                saturated_ticks, degraded`` (see :class:`~backend.study.snapshots.TrialQuality`).

        Raises:
            NotFound: unknown trial. StudyError: bad columns or quality, or telemetry already
                stored.
        """
        arrays = validate_columns(trial_id, columns)
        parsed = None if quality is None else parse_quality(trial_id, quality)
        with self._lock:
            trial = repository.trial_by_id(self._connection, trial_id)
            if trial is None:
                raise NotFound(f"no trial {trial_id!r} to attach telemetry to")
            records.require_no_telemetry(self._connection, trial_id)
        path = self._traces.save(trial.session_id, trial_id, arrays)
        handoff = TraceHandoff(trial_id=trial_id, path=path, rows=len(arrays["t"]), quality=parsed)
        with self._act(trial.session_id, "system", view=False) as act:
            records.require_no_telemetry(self._connection, trial_id)
            after = act.link(trial_id, handoff)
            act.audit("save_telemetry", {}, after, trial_id=trial_id, detail=path)

    def load_telemetry(self, trial_id: str) -> dict[str, npt.NDArray[np.generic]]:
        """The stored trace of a trial, by column name."""
        with self._lock:
            path = records.telemetry_path(self._connection, trial_id)
        if path is None:
            raise NotFound(f"no telemetry stored for trial {trial_id!r}")
        return self._traces.load(path)

    # ----------------------------------------------------------------- export and audit

    def export_session_csv(self, session_id: str, out_dir: Path) -> Path:
        """Write ``<participant>_<experiment>_<date>.csv`` (one row per trial); never
        overwrites: an existing name gets ``_2``, ``_3``, …"""
        with self._lock:
            session = repository.session(self._connection, session_id)
            rows = export_rows(self._connection, session_id)
        return export_ratings(session, rows, Path(out_dir))

    def export_session_answers_csv(self, session_id: str, out_dir: Path) -> Path | None:
        """Write the answers CSV of a session with questions
        (``<participant>_<experiment>_<date>_answers.csv``, :mod:`backend.store.answer_rows`);
        None when its experiment asks none."""
        with self._lock:
            return export_answers(self._connection, session_id, Path(out_dir))

    def export_trial_trace_csv(self, trial_id: str, out_dir: Path) -> Path:
        """Write one trial's trace as CSV
        (``<participant>_<experiment>_<date>_trial<NN>_<trial_id>.csv``, phase as words)."""
        with self._lock:
            stem, path = trace_export_name(self._connection, trial_id)
        return self._traces.export_csv(path, Path(out_dir), stem)

    def audit_log(self, session_id: str) -> list[AuditEntry]:
        """The session's audit entries, oldest first. There is no API to change them."""
        with self._lock:
            repository.session(self._connection, session_id)
            return records.audit(self._connection, session_id)
