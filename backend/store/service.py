"""The session service: the study protocol on top of the durable store.

Thread-safe: every public method holds one lock for its database work, and every write is one
``BEGIN IMMEDIATE … COMMIT`` transaction (also safe against a second process on the same file).
A method returns only after its transaction has committed, so an acknowledged rating is on disk.
On construction the schema is migrated and sessions are recovered: a trial that was running when
the process died is marked interrupted and re-queued by the experiment's policy.
"""

from __future__ import annotations

import json
import re
import secrets
import sqlite3
import threading
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import numpy.typing as npt

from backend.store import assemble, telemetry
from backend.store.database import connect, write_transaction
from backend.store.export import create_unique, ratings_stem, write_ratings_csv
from backend.store.migrations import migrate
from backend.store.rows import export_rows
from backend.study.design import ExperimentDesign, load_designs
from backend.study.errors import (
    IdempotencyConflict,
    InvalidTransition,
    NotFound,
    StudyError,
)
from backend.study.states import (
    REPEATABLE,
    VOIDABLE,
    Action,
    SessionState,
    TrialStatus,
    require,
    require_actor,
)
from backend.study.trials import build_trial_list
from backend.study.views import (
    AuditEntry,
    ExperimentSummary,
    Note,
    RatingReceipt,
    SessionView,
    TrialView,
)

_PARTICIPANT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")
_MAX_TEXT = 2000
_MAX_KEY = 200
_SET_STRIDE = 1_000_000.0
RECOVERY_REASON = "the server stopped while the trial was running (recovered at restart)"


def _utc_now() -> datetime:
    return datetime.now(UTC)


def _text(value: str, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InvalidTransition(f"{what} must be a non-empty text (1–{_MAX_TEXT} characters)")
    if len(value) > _MAX_TEXT:
        raise InvalidTransition(f"{what} is {len(value)} characters; at most {_MAX_TEXT}")
    return value.strip()


class SessionService:
    """Sessions of rating experiments, stored in SQLite at ``db_path``.

    Args:
        db_path: the database file; its folder also holds ``traces/`` (telemetry .npz files).
        experiments_dir: the folder of experiment definitions (``*.toml``).
        clock: returns the current time (UTC); injectable for tests.
        recover: mark trials left running by a dead process as interrupted. Only the process
            that runs sessions may do this; a reader beside a live server (``crepitus export``)
            passes False so it does not cut a trial in progress.
    """

    def __init__(
        self,
        db_path: Path,
        experiments_dir: Path,
        clock: Callable[[], datetime] = _utc_now,
        recover: bool = True,
    ) -> None:
        self._db_path = Path(db_path)
        self._data_dir = self._db_path.parent
        self._experiments_dir = Path(experiments_dir)
        self._clock = clock
        self._lock = threading.RLock()
        self._designs: dict[str, ExperimentDesign] = {}
        self._connection = connect(self._db_path)
        migrate(self._connection)
        if recover:
            self._recover()

    @property
    def db_path(self) -> Path:
        return self._db_path

    def close(self) -> None:
        with self._lock:
            self._connection.close()

    # ----------------------------------------------------------------- internals

    def _now(self) -> str:
        return (
            self._clock().astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")
        )

    def _session(self, session_id: str) -> sqlite3.Row:
        row: sqlite3.Row | None = self._connection.execute(
            "SELECT * FROM sessions WHERE session_id = ?", (session_id,)
        ).fetchone()
        if row is None:
            raise NotFound(f"no session {session_id!r}; list sessions to see the valid ids")
        return row

    def _trial(self, session_id: str, trial_id: str) -> sqlite3.Row:
        row: sqlite3.Row | None = self._connection.execute(
            "SELECT * FROM trials WHERE trial_id = ? AND session_id = ?", (trial_id, session_id)
        ).fetchone()
        if row is None:
            raise NotFound(f"session {session_id} has no trial {trial_id!r}")
        return row

    def _design_of(self, session: sqlite3.Row) -> ExperimentDesign:
        session_id: str = session["session_id"]
        design = self._designs.get(session_id)
        if design is None:
            design = ExperimentDesign.from_json(
                session["design_json"], f"session {session_id} (stored design)"
            )
            self._designs[session_id] = design
        return design

    def _open_trial(self, session_id: str) -> sqlite3.Row | None:
        row: sqlite3.Row | None = self._connection.execute(
            "SELECT * FROM trials WHERE session_id = ? AND status IN (?, ?) ORDER BY seq LIMIT 1",
            (session_id, TrialStatus.RUNNING, TrialStatus.AWAITING_RATING),
        ).fetchone()
        return row

    def _first_pending(self, session_id: str) -> sqlite3.Row | None:
        row: sqlite3.Row | None = self._connection.execute(
            "SELECT * FROM trials WHERE session_id = ? AND status = ? ORDER BY seq LIMIT 1",
            (session_id, TrialStatus.PENDING),
        ).fetchone()
        return row

    def _after_trial(self, session_id: str) -> SessionState:
        """READY while trials are pending, else COMPLETED."""
        return SessionState.READY if self._first_pending(session_id) else SessionState.COMPLETED

    def _audit(
        self,
        session_id: str,
        actor: str,
        action: str,
        before: Mapping[str, object],
        after: Mapping[str, object],
        trial_id: str | None = None,
        detail: str | None = None,
    ) -> None:
        self._connection.execute(
            "INSERT INTO audit (session_id, at, actor, action, trial_id, before_json, after_json,"
            " detail) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                session_id,
                self._now(),
                actor,
                action,
                trial_id,
                json.dumps(dict(before), sort_keys=True),
                json.dumps(dict(after), sort_keys=True),
                detail,
            ),
        )

    def _set_state(
        self, session_id: str, state: SessionState, paused_from: SessionState | None = None
    ) -> None:
        self._connection.execute(
            "UPDATE sessions SET state = ?, paused_from = ?, updated_at = ? WHERE session_id = ?",
            (state, paused_from, self._now(), session_id),
        )

    def _set_trial(self, trial_id: str, status: TrialStatus, **fields: object) -> None:
        assignments = "".join(f", {name} = ?" for name in fields)
        self._connection.execute(
            f"UPDATE trials SET status = ?{assignments} WHERE trial_id = ?",
            (status, *fields.values(), trial_id),
        )

    def _seq_for(self, original: sqlite3.Row, where: str) -> float:
        """Ordering key for an attempt of ``original``: ``"append"`` = end of its set
        (PsychoPy's ``append``), ``"next"`` = just before the first pending trial."""
        session_id: str = original["session_id"]
        if where == "append":
            last_in_set = self._connection.execute(
                "SELECT MAX(seq) FROM trials WHERE session_id = ? AND set_number = ?",
                (session_id, original["set_number"]),
            ).fetchone()[0]
            return float(last_in_set) + 1.0
        pending = self._first_pending(session_id)
        if pending is None:
            last = self._connection.execute(
                "SELECT MAX(seq) FROM trials WHERE session_id = ?", (session_id,)
            ).fetchone()[0]
            return float(last) + 1.0
        previous = self._connection.execute(
            "SELECT MAX(seq) FROM trials WHERE session_id = ? AND seq < ?",
            (session_id, pending["seq"]),
        ).fetchone()[0]
        low = float(previous) if previous is not None else float(pending["seq"]) - 1.0
        return (low + float(pending["seq"])) / 2.0

    def _queue_attempt(self, original: sqlite3.Row, where: str) -> str:
        """Insert a fresh pending attempt of ``original``'s combination; returns its id."""
        trial_id = "t" + secrets.token_hex(8)
        self._connection.execute(
            "INSERT INTO trials (trial_id, session_id, seq, set_number, combination, params_json,"
            " status, repeat_of) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                trial_id,
                original["session_id"],
                self._seq_for(original, where),
                original["set_number"],
                original["combination"],
                original["params_json"],
                TrialStatus.PENDING,
                original["trial_id"],
            ),
        )
        return trial_id

    def _interrupt(
        self,
        session: sqlite3.Row,
        trial: sqlite3.Row,
        reason: str,
        actor: str,
        ended_at: str | None,
    ) -> None:
        session_id: str = session["session_id"]
        policy = self._design_of(session).spec.protocol.interrupted
        self._set_trial(
            trial["trial_id"], TrialStatus.INTERRUPTED, ended_at=ended_at, reason=reason
        )
        attempt = self._queue_attempt(trial, "append" if policy == "append" else "next")
        self._set_state(session_id, SessionState.READY)
        self._audit(
            session_id,
            actor,
            Action.INTERRUPT_TRIAL,
            {"state": session["state"], "trial_status": trial["status"]},
            {
                "state": SessionState.READY,
                "trial_status": TrialStatus.INTERRUPTED,
                "requeued_as": attempt,
                "policy": policy,
            },
            trial_id=trial["trial_id"],
            detail=reason,
        )

    def _recover(self) -> None:
        with self._lock, write_transaction(self._connection):
            for session in self._connection.execute(
                "SELECT * FROM sessions WHERE state = ?", (SessionState.RUNNING,)
            ).fetchall():
                trial = self._open_trial(session["session_id"])
                if trial is not None and trial["status"] == TrialStatus.RUNNING:
                    self._interrupt(session, trial, RECOVERY_REASON, "system", None)
                else:
                    state = self._after_trial(session["session_id"])
                    self._set_state(session["session_id"], state)
                    self._audit(
                        session["session_id"],
                        "system",
                        "recover",
                        {"state": session["state"]},
                        {"state": state},
                        detail="running session without a running trial",
                    )

    def _view(self, session_id: str) -> SessionView:
        session = self._session(session_id)
        return assemble.session_view(self._connection, session, self._design_of(session))

    def _trial_view(self, session_id: str, trial_id: str) -> TrialView:
        view = self._view(session_id)
        return next(t for t in view.trials if t.trial_id == trial_id)

    def _load_design(self, name: str) -> ExperimentDesign:
        designs, errors = load_designs(self._experiments_dir)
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
        designs, _ = load_designs(self._experiments_dir)
        return [assemble.experiment_summary(designs[name]) for name in sorted(designs)]

    def experiment_errors(self) -> dict[str, str]:
        """Invalid experiment files and why, by file path."""
        return load_designs(self._experiments_dir)[1]

    # ----------------------------------------------------------------- sessions

    def create_session(
        self, experiment: str, participant: str, actor: str, seed: int | None = None
    ) -> SessionView:
        """A new session of ``experiment`` for a pseudonymous ``participant`` code.

        The seed is drawn at random unless given; the full trial list is stored at once, so the
        order survives any restart.
        """
        require_actor(actor)
        if not isinstance(participant, str) or not _PARTICIPANT.fullmatch(participant):
            raise InvalidTransition(
                f"participant must be a pseudonymous code of 1–32 letters, digits, '_' or '-' "
                f"starting with a letter or digit (no names, no spaces), got {participant!r}"
            )
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63
        ):
            raise InvalidTransition(f"seed must be an integer in [0, 2**63), got {seed!r}")
        design = self._load_design(experiment)
        chosen_seed = secrets.randbits(32) if seed is None else seed
        planned = build_trial_list(design, chosen_seed)
        session_id = "s" + secrets.token_hex(6)
        now = self._now()
        with self._lock, write_transaction(self._connection):
            self._connection.execute(
                "INSERT INTO sessions (session_id, participant, experiment, experiment_version,"
                " design_json, seed, state, created_at, updated_at)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    participant,
                    design.name,
                    design.version,
                    design.to_json(),
                    chosen_seed,
                    SessionState.CREATED,
                    now,
                    now,
                ),
            )
            self._connection.executemany(
                "INSERT INTO trials (trial_id, session_id, seq, set_number, combination,"
                " params_json, status) VALUES (?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        "t" + secrets.token_hex(8),
                        session_id,
                        trial.set_number * _SET_STRIDE + trial.index_in_set,
                        trial.set_number,
                        trial.combination,
                        json.dumps(trial.params.as_symbols()),
                        TrialStatus.PENDING,
                    )
                    for trial in planned
                ],
            )
            self._audit(
                session_id,
                actor,
                "create_session",
                {},
                {
                    "state": SessionState.CREATED,
                    "participant": participant,
                    "experiment": design.name,
                    "experiment_version": design.version,
                    "seed": chosen_seed,
                    "trials": len(planned),
                },
            )
            self._designs[session_id] = design
        with self._lock:
            return self._view(session_id)

    def get_session(self, session_id: str) -> SessionView:
        with self._lock:
            return self._view(session_id)

    def list_sessions(self) -> list[SessionView]:
        with self._lock:
            ids = [
                row[0]
                for row in self._connection.execute(
                    "SELECT session_id FROM sessions ORDER BY created_at, session_id"
                )
            ]
            return [self._view(session_id) for session_id in ids]

    # ----------------------------------------------------------------- trials

    def start_trial(self, session_id: str, actor: str) -> TrialView:
        """Start the next pending trial; its ``params`` go to the controller."""
        require_actor(actor)
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                require(SessionState(session["state"]), Action.START_TRIAL, session_id)
                trial = self._first_pending(session_id)
                if trial is None:
                    raise InvalidTransition(f"session {session_id} has no pending trial to start")
                self._set_trial(trial["trial_id"], TrialStatus.RUNNING, started_at=self._now())
                self._set_state(session_id, SessionState.RUNNING)
                self._audit(
                    session_id,
                    actor,
                    Action.START_TRIAL,
                    {"state": session["state"], "trial_status": TrialStatus.PENDING},
                    {"state": SessionState.RUNNING, "trial_status": TrialStatus.RUNNING},
                    trial_id=trial["trial_id"],
                )
            return self._trial_view(session_id, trial["trial_id"])

    def end_trial(self, session_id: str, actor: str) -> SessionView:
        """End the running trial (at its time or early); the session then awaits a rating."""
        require_actor(actor)
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                require(SessionState(session["state"]), Action.END_TRIAL, session_id)
                trial = self._open_trial(session_id)
                if trial is None or trial["status"] != TrialStatus.RUNNING:
                    raise InvalidTransition(f"session {session_id} has no running trial to end")
                self._set_trial(
                    trial["trial_id"], TrialStatus.AWAITING_RATING, ended_at=self._now()
                )
                self._set_state(session_id, SessionState.AWAITING_RATING)
                self._audit(
                    session_id,
                    actor,
                    Action.END_TRIAL,
                    {"state": session["state"], "trial_status": TrialStatus.RUNNING},
                    {
                        "state": SessionState.AWAITING_RATING,
                        "trial_status": TrialStatus.AWAITING_RATING,
                    },
                    trial_id=trial["trial_id"],
                )
            return self._view(session_id)

    def interrupt_trial(self, session_id: str, reason: str, actor: str) -> SessionView:
        """Cut the running trial (fault, e-stop, experimenter); it is re-queued at the end of its
        set or repeated next, as the experiment's ``interrupted`` policy says."""
        require_actor(actor)
        why = _text(reason, "the interruption reason")
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                require(SessionState(session["state"]), Action.INTERRUPT_TRIAL, session_id)
                trial = self._open_trial(session_id)
                if trial is None or trial["status"] != TrialStatus.RUNNING:
                    raise InvalidTransition(
                        f"session {session_id} has no running trial to interrupt"
                    )
                self._interrupt(session, trial, why, actor, self._now())
            return self._view(session_id)

    def repeat_trial(self, session_id: str, trial_id: str, reason: str, actor: str) -> SessionView:
        """Queue an interrupted or voided trial's combination to run next.

        If a pending re-queued attempt of it exists (``append`` policy), that attempt is moved
        forward instead of adding another.
        """
        require_actor(actor)
        why = _text(reason, "the repeat reason")
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                require(SessionState(session["state"]), Action.REPEAT_TRIAL, session_id)
                trial = self._trial(session_id, trial_id)
                if TrialStatus(trial["status"]) not in REPEATABLE:
                    raise InvalidTransition(
                        f"trial {trial_id} is {trial['status']}; only "
                        f"{' or '.join(sorted(REPEATABLE))} trials can be repeated"
                    )
                attempts = self._connection.execute(
                    "SELECT * FROM trials WHERE repeat_of = ? ORDER BY seq", (trial_id,)
                ).fetchall()
                done = [a for a in attempts if a["status"] != TrialStatus.PENDING]
                if done:
                    raise InvalidTransition(
                        f"trial {trial_id} was already repeated as {done[0]['trial_id']} "
                        f"({done[0]['status']}); repeat that one instead if it was cut"
                    )
                for attempt in attempts:
                    self._connection.execute(
                        "DELETE FROM trials WHERE trial_id = ?", (attempt["trial_id"],)
                    )
                new_id = self._queue_attempt(trial, "next")
                self._audit(
                    session_id,
                    actor,
                    Action.REPEAT_TRIAL,
                    {
                        "state": session["state"],
                        "pending_attempts": [a["trial_id"] for a in attempts],
                    },
                    {"state": session["state"], "queued_next": new_id},
                    trial_id=trial_id,
                    detail=why,
                )
            return self._view(session_id)

    def void_trial(self, session_id: str, trial_id: str, reason: str, actor: str) -> SessionView:
        """Exclude a trial from the data, with a reason. A voided running trial ends at once; a
        voided pending trial is skipped. The trial's rating, if any, is kept but not counted."""
        require_actor(actor)
        why = _text(reason, "the void reason")
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                state = SessionState(session["state"])
                require(state, Action.VOID_TRIAL, session_id)
                trial = self._trial(session_id, trial_id)
                status = TrialStatus(trial["status"])
                if status not in VOIDABLE:
                    raise InvalidTransition(
                        f"trial {trial_id} is {status.value}; only "
                        f"{', '.join(sorted(VOIDABLE))} trials can be voided"
                    )
                fields: dict[str, object] = {"reason": why}
                if status is TrialStatus.RUNNING:
                    fields["ended_at"] = self._now()
                self._set_trial(trial_id, TrialStatus.VOIDED, **fields)
                new_state, paused_from = (
                    state,
                    (SessionState(session["paused_from"]) if session["paused_from"] else None),
                )
                if status in (TrialStatus.RUNNING, TrialStatus.AWAITING_RATING):
                    if state is SessionState.PAUSED:
                        paused_from = self._after_trial(session_id)
                    else:
                        new_state = self._after_trial(session_id)
                elif state in (SessionState.CREATED, SessionState.READY):
                    new_state = self._after_trial(session_id)
                elif state is SessionState.PAUSED and paused_from in (
                    SessionState.CREATED,
                    SessionState.READY,
                ):
                    paused_from = self._after_trial(session_id)
                if new_state is not state or paused_from != session["paused_from"]:
                    self._set_state(session_id, new_state, paused_from)
                self._audit(
                    session_id,
                    actor,
                    Action.VOID_TRIAL,
                    {"state": state, "trial_status": status},
                    {"state": new_state, "trial_status": TrialStatus.VOIDED},
                    trial_id=trial_id,
                    detail=why,
                )
            return self._view(session_id)

    def pause(self, session_id: str, actor: str, reason: str | None = None) -> SessionView:
        """Pause between trials (or while a rating is awaited); not while a trial runs."""
        require_actor(actor)
        why = None if reason is None else _text(reason, "the pause reason")
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                state = SessionState(session["state"])
                require(state, Action.PAUSE, session_id)
                self._set_state(session_id, SessionState.PAUSED, paused_from=state)
                self._audit(
                    session_id,
                    actor,
                    Action.PAUSE,
                    {"state": state},
                    {"state": SessionState.PAUSED, "paused_from": state},
                    detail=why,
                )
            return self._view(session_id)

    def resume(self, session_id: str, actor: str) -> SessionView:
        """Return to the state the session was paused from."""
        require_actor(actor)
        with self._lock:
            with write_transaction(self._connection):
                session = self._session(session_id)
                state = SessionState(session["state"])
                require(state, Action.RESUME, session_id)
                target = SessionState(session["paused_from"] or SessionState.READY)
                self._set_state(session_id, target)
                self._audit(session_id, actor, Action.RESUME, {"state": state}, {"state": target})
            return self._view(session_id)

    def add_note(self, session_id: str, trial_id: str | None, text: str, actor: str) -> Note:
        """Attach a note to a trial (or to the session when ``trial_id`` is None)."""
        require_actor(actor)
        body = _text(text, "the note")
        with self._lock:
            with write_transaction(self._connection):
                self._session(session_id)
                if trial_id is not None:
                    self._trial(session_id, trial_id)
                at = self._now()
                cursor = self._connection.execute(
                    "INSERT INTO notes (session_id, trial_id, text, actor, at)"
                    " VALUES (?, ?, ?, ?, ?)",
                    (session_id, trial_id, body, actor, at),
                )
                note_id = int(cursor.lastrowid or 0)
                self._audit(
                    session_id,
                    actor,
                    "add_note",
                    {},
                    {"note_id": note_id},
                    trial_id=trial_id,
                    detail=body,
                )
            return Note(note_id=note_id, trial_id=trial_id, text=body, actor=actor, at=at)

    # ----------------------------------------------------------------- ratings

    def submit_rating(
        self, session_id: str, trial_id: str, value: float, idempotency_key: str, actor: str
    ) -> RatingReceipt:
        """Record the rating of the trial awaiting it; returns after the COMMIT.

        A retry with the same ``idempotency_key`` and the same submission returns the original
        receipt (``replayed=True``) and stores nothing; the same key with a different session,
        trial or value raises :class:`IdempotencyConflict`.
        """
        require_actor(actor)
        if not isinstance(idempotency_key, str) or not 1 <= len(idempotency_key) <= _MAX_KEY:
            raise InvalidTransition(
                f"idempotency_key must be a client-generated text of 1–{_MAX_KEY} characters, "
                f"got {idempotency_key!r}"
            )
        with self._lock, write_transaction(self._connection):
            session = self._session(session_id)
            design = self._design_of(session)
            previous = self._connection.execute(
                "SELECT * FROM ratings WHERE idempotency_key = ?", (idempotency_key,)
            ).fetchone()
            if previous is not None:
                return self._replay(previous, session_id, trial_id, value, design)
            trial = self._trial(session_id, trial_id)
            require(SessionState(session["state"]), Action.SUBMIT_RATING, session_id)
            if trial["status"] != TrialStatus.AWAITING_RATING:
                current = self._open_trial(session_id)
                raise InvalidTransition(
                    f"trial {trial_id} is {trial['status']}, not awaiting a rating; the trial "
                    f"awaiting one is {current['trial_id'] if current else 'none'}"
                )
            rating = design.scale.validate(value)
            now = self._now()
            cursor = self._connection.execute(
                "INSERT INTO ratings (session_id, trial_id, value, idempotency_key, actor,"
                " recorded_at) VALUES (?, ?, ?, ?, ?, ?)",
                (session_id, trial_id, rating, idempotency_key, actor, now),
            )
            self._set_trial(trial_id, TrialStatus.RATED)
            state = self._after_trial(session_id)
            self._set_state(session_id, state)
            self._audit(
                session_id,
                actor,
                Action.SUBMIT_RATING,
                {
                    "state": SessionState.AWAITING_RATING,
                    "trial_status": TrialStatus.AWAITING_RATING,
                },
                {"state": state, "trial_status": TrialStatus.RATED, "rating": rating},
                trial_id=trial_id,
            )
            return RatingReceipt(
                rating_id=int(cursor.lastrowid or 0),
                session_id=session_id,
                trial_id=trial_id,
                value=rating,
                idempotency_key=idempotency_key,
                recorded_at=now,
                replayed=False,
                session_state=state,
            )

    def _replay(
        self,
        previous: sqlite3.Row,
        session_id: str,
        trial_id: str,
        value: float,
        design: ExperimentDesign,
    ) -> RatingReceipt:
        try:
            same_value = design.scale.validate(value) == previous["value"]
        except StudyError:
            same_value = False
        if (
            previous["session_id"] != session_id
            or previous["trial_id"] != trial_id
            or not (same_value)
        ):
            raise IdempotencyConflict(
                f"idempotency key {previous['idempotency_key']!r} was already used for rating "
                f"{previous['value']} of trial {previous['trial_id']} in session "
                f"{previous['session_id']}; use a new key for a different submission"
            )
        state = SessionState(self._session(session_id)["state"])
        return RatingReceipt(
            rating_id=int(previous["rating_id"]),
            session_id=session_id,
            trial_id=trial_id,
            value=float(previous["value"]),
            idempotency_key=previous["idempotency_key"],
            recorded_at=previous["recorded_at"],
            replayed=True,
            session_state=state,
        )

    # ----------------------------------------------------------------- telemetry

    def save_telemetry(self, trial_id: str, columns: Mapping[str, npt.ArrayLike]) -> None:
        """Store a trial's full-rate trace (columns t, phi, phi_dot, theta, torque, command,
        phase, flags) as ``traces/<session>/<trial>.npz``. The file is written without holding
        the service lock, so ratings are not delayed; only the linking row is.

        Raises:
            NotFound: unknown trial. StudyError: bad columns, or telemetry already stored.
        """
        arrays = telemetry.validate_columns(trial_id, columns)
        with self._lock:
            row = self._connection.execute(
                "SELECT session_id FROM trials WHERE trial_id = ?", (trial_id,)
            ).fetchone()
            if row is None:
                raise NotFound(f"no trial {trial_id!r} to attach telemetry to")
            self._check_no_telemetry(trial_id)
        session_id: str = row["session_id"]
        path = telemetry.trace_path(self._data_dir, session_id, trial_id)
        telemetry.write_trace(path, arrays)
        rows = len(arrays["t"])
        with self._lock, write_transaction(self._connection):
            self._check_no_telemetry(trial_id)
            self._connection.execute(
                "INSERT INTO telemetry (trial_id, path, row_count, saved_at) VALUES (?, ?, ?, ?)",
                (trial_id, str(path.relative_to(self._data_dir)), rows, self._now()),
            )
            self._audit(
                session_id,
                "system",
                "save_telemetry",
                {},
                {"rows": rows},
                trial_id=trial_id,
                detail=str(path.relative_to(self._data_dir)),
            )

    def _check_no_telemetry(self, trial_id: str) -> None:
        if self._connection.execute(
            "SELECT 1 FROM telemetry WHERE trial_id = ?", (trial_id,)
        ).fetchone():
            raise StudyError(
                f"telemetry of trial {trial_id} is already stored; a trial has one "
                "trace (a repeated attempt is a new trial)"
            )

    def load_telemetry(self, trial_id: str) -> dict[str, npt.NDArray[np.generic]]:
        """The stored trace of a trial, by column name."""
        with self._lock:
            row = self._connection.execute(
                "SELECT path FROM telemetry WHERE trial_id = ?", (trial_id,)
            ).fetchone()
        if row is None:
            raise NotFound(f"no telemetry stored for trial {trial_id!r}")
        return telemetry.read_trace(self._data_dir / row["path"])

    # ----------------------------------------------------------------- export and audit

    def export_session_csv(self, session_id: str, out_dir: Path) -> Path:
        """Write ``<participant>_<experiment>_<date>.csv`` (one row per trial); never
        overwrites: an existing name gets ``_2``, ``_3``, …"""
        with self._lock:
            session = self._session(session_id)
            rows = export_rows(self._connection, session_id)
        stem = ratings_stem(session["participant"], session["experiment"], session["created_at"])
        return create_unique(
            Path(out_dir), stem, ".csv", lambda handle: write_ratings_csv(handle, rows)
        )

    def export_trial_trace_csv(self, trial_id: str, out_dir: Path) -> Path:
        """Write one trial's trace as CSV
        (``<participant>_<experiment>_<date>_trial<NN>_<trial_id>.csv``, phase as words)."""
        with self._lock:
            row = self._connection.execute(
                "SELECT session_id FROM trials WHERE trial_id = ?", (trial_id,)
            ).fetchone()
            if row is None:
                raise NotFound(f"no trial {trial_id!r}")
            session = self._session(row["session_id"])
            overall = next(
                r["overall_index"]
                for r in export_rows(self._connection, row["session_id"])
                if r["trial_id"] == trial_id
            )
        arrays = self.load_telemetry(trial_id)
        stem = ratings_stem(session["participant"], session["experiment"], session["created_at"])
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for number in range(1, 10_000):
            suffix = "" if number == 1 else f"_{number}"
            path = out / f"{stem}_trial{int(str(overall)):02d}_{trial_id}{suffix}.csv"
            try:
                telemetry.write_trace_csv(path, arrays)
            except FileExistsError:
                continue
            return path
        raise FileExistsError(f"{out}: too many trace exports of trial {trial_id}")

    def audit_log(self, session_id: str) -> list[AuditEntry]:
        """The session's audit entries, oldest first. There is no API to change them."""
        with self._lock:
            self._session(session_id)
            return [
                assemble.audit_entry(row)
                for row in self._connection.execute(
                    "SELECT * FROM audit WHERE session_id = ? ORDER BY entry_id", (session_id,)
                )
            ]
