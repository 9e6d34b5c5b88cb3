"""SQL of the store, one helper per statement, returning typed rows.

Every helper takes the connection; none commits (the caller holds the transaction, see
:func:`backend.store.database.write_transaction`). Rows come back as frozen dataclasses, never
as ``sqlite3.Row`` or ``dict[str, object]``.
"""

from __future__ import annotations

import json
import secrets
import sqlite3
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

from backend.study.errors import NotFound
from backend.study.snapshots import AuditEntry, Note, TrialQuality
from backend.study.states import SessionState, TrialStatus

#: The quality fields, in the order of the ``trial_quality`` table and the export.
QUALITY_FIELDS: Final = (
    "ticks",
    "new_sample_fraction",
    "longest_gap_ms",
    "bad_frames",
    "crc_errors",
    "saturated_ticks",
    "degraded",
)


@dataclass(frozen=True, slots=True)
class SessionRow:
    session_id: str
    participant: str
    experiment: str
    experiment_version: str
    design_json: str
    seed: int
    state: SessionState
    paused_from: SessionState | None
    created_at: str
    updated_at: str


@dataclass(frozen=True, slots=True)
class TrialRow:
    """One trial attempt; ``seq`` orders the session (set s, position i → s·10⁶ + i)."""

    trial_id: str
    session_id: str
    seq: float
    set_number: int
    combination: int
    params_json: str
    status: TrialStatus
    repeat_of: str | None = None
    started_at: str | None = None
    ended_at: str | None = None
    reason: str | None = None


@dataclass(frozen=True, slots=True)
class RatingRow:
    rating_id: int
    session_id: str
    trial_id: str
    value: float
    idempotency_key: str
    actor: str
    recorded_at: str


@dataclass(frozen=True, slots=True)
class TrialRecord:
    """A trial as read for snapshots and exports: its row, rating, trace link and quality,
    and its 1-based ranks in the session's order."""

    row: TrialRow
    overall_index: int
    index_in_set: int
    params: dict[str, float]
    rating: float | None
    rating_time: str | None
    has_telemetry: bool
    quality: TrialQuality | None

    @property
    def trace_missing(self) -> bool:
        """It ran (started, no longer running) and no trace is stored."""
        row = self.row
        return (
            row.started_at is not None
            and row.status is not TrialStatus.RUNNING
            and not self.has_telemetry
        )


def new_trial_id() -> str:
    return "t" + secrets.token_hex(8)


def params_json(symbols: Mapping[str, float]) -> str:
    """A trial's parameters as stored (keyed by paper symbol)."""
    return json.dumps(dict(symbols))


# ------------------------------------------------------------------------------- sessions


def _session(row: sqlite3.Row) -> SessionRow:
    return SessionRow(
        session_id=row["session_id"],
        participant=row["participant"],
        experiment=row["experiment"],
        experiment_version=row["experiment_version"],
        design_json=row["design_json"],
        seed=int(row["seed"]),
        state=SessionState(row["state"]),
        paused_from=None if row["paused_from"] is None else SessionState(row["paused_from"]),
        created_at=row["created_at"],
        updated_at=row["updated_at"],
    )


def session(connection: sqlite3.Connection, session_id: str) -> SessionRow:
    """Raises: NotFound."""
    row = connection.execute(
        "SELECT * FROM sessions WHERE session_id = ?", (session_id,)
    ).fetchone()
    if row is None:
        raise NotFound(f"no session {session_id!r}; list sessions to see the valid ids")
    return _session(row)


def session_ids(connection: sqlite3.Connection) -> list[str]:
    """Every session, in creation order."""
    return [
        row[0]
        for row in connection.execute(
            "SELECT session_id FROM sessions ORDER BY created_at, session_id"
        )
    ]


def sessions_in(connection: sqlite3.Connection, state: SessionState) -> list[SessionRow]:
    rows = connection.execute("SELECT * FROM sessions WHERE state = ?", (state,)).fetchall()
    return [_session(row) for row in rows]


def insert_session(connection: sqlite3.Connection, row: SessionRow) -> None:
    connection.execute(
        "INSERT INTO sessions (session_id, participant, experiment, experiment_version,"
        " design_json, seed, state, paused_from, created_at, updated_at)"
        " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            row.session_id,
            row.participant,
            row.experiment,
            row.experiment_version,
            row.design_json,
            row.seed,
            row.state,
            row.paused_from,
            row.created_at,
            row.updated_at,
        ),
    )


def set_state(
    connection: sqlite3.Connection,
    session_id: str,
    state: SessionState,
    paused_from: SessionState | None,
    now: str,
) -> None:
    connection.execute(
        "UPDATE sessions SET state = ?, paused_from = ?, updated_at = ? WHERE session_id = ?",
        (state, paused_from, now, session_id),
    )


# ------------------------------------------------------------------------------- trials


def _trial(row: sqlite3.Row) -> TrialRow:
    return TrialRow(
        trial_id=row["trial_id"],
        session_id=row["session_id"],
        seq=float(row["seq"]),
        set_number=int(row["set_number"]),
        combination=int(row["combination"]),
        params_json=row["params_json"],
        status=TrialStatus(row["status"]),
        repeat_of=row["repeat_of"],
        started_at=row["started_at"],
        ended_at=row["ended_at"],
        reason=row["reason"],
    )


def _one_trial(
    connection: sqlite3.Connection, sql: str, args: tuple[object, ...]
) -> TrialRow | None:
    row = connection.execute(sql, args).fetchone()
    return None if row is None else _trial(row)


def trial(connection: sqlite3.Connection, session_id: str, trial_id: str) -> TrialRow:
    """Raises: NotFound (also for a trial of another session)."""
    found = _one_trial(
        connection,
        "SELECT * FROM trials WHERE trial_id = ? AND session_id = ?",
        (trial_id, session_id),
    )
    if found is None:
        raise NotFound(f"session {session_id} has no trial {trial_id!r}")
    return found


def trial_by_id(connection: sqlite3.Connection, trial_id: str) -> TrialRow | None:
    return _one_trial(connection, "SELECT * FROM trials WHERE trial_id = ?", (trial_id,))


def open_trial(connection: sqlite3.Connection, session_id: str) -> TrialRow | None:
    """The trial running or awaiting its rating."""
    return _one_trial(
        connection,
        "SELECT * FROM trials WHERE session_id = ? AND status IN (?, ?) ORDER BY seq LIMIT 1",
        (session_id, TrialStatus.RUNNING, TrialStatus.AWAITING_RATING),
    )


def first_pending(
    connection: sqlite3.Connection, session_id: str, excluding: str | None = None
) -> TrialRow | None:
    """The next pending trial in run order (other than ``excluding``)."""
    return _one_trial(
        connection,
        "SELECT * FROM trials WHERE session_id = ? AND status = ? AND trial_id IS NOT ?"
        " ORDER BY seq LIMIT 1",
        (session_id, TrialStatus.PENDING, excluding),
    )


def insert_trials(connection: sqlite3.Connection, rows: Sequence[TrialRow]) -> None:
    connection.executemany(
        "INSERT INTO trials (trial_id, session_id, seq, set_number, combination, params_json,"
        " status, repeat_of) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        [
            (
                r.trial_id,
                r.session_id,
                r.seq,
                r.set_number,
                r.combination,
                r.params_json,
                r.status,
                r.repeat_of,
            )
            for r in rows
        ],
    )


def set_trial(
    connection: sqlite3.Connection, trial_id: str, status: TrialStatus, **fields: object
) -> None:
    """Set the status and any of ``started_at``, ``ended_at``, ``reason``."""
    unknown = set(fields) - {"started_at", "ended_at", "reason"}
    if unknown:
        raise ValueError(f"set_trial: unknown fields {sorted(unknown)}")
    assignments = "".join(f", {name} = ?" for name in fields)
    connection.execute(
        f"UPDATE trials SET status = ?{assignments} WHERE trial_id = ?",
        (status, *fields.values(), trial_id),
    )


def attempts_of(connection: sqlite3.Connection, trial_id: str) -> list[TrialRow]:
    rows = connection.execute(
        "SELECT * FROM trials WHERE repeat_of = ? ORDER BY seq", (trial_id,)
    ).fetchall()
    return [_trial(row) for row in rows]


def delete_trial(connection: sqlite3.Connection, trial_id: str) -> None:
    connection.execute("DELETE FROM trials WHERE trial_id = ?", (trial_id,))


def seq_for(
    connection: sqlite3.Connection, original: TrialRow, where: Literal["append", "next"]
) -> float:
    """Ordering key for a new attempt of ``original``: ``"append"`` = end of its set
    (PsychoPy's ``append``), ``"next"`` = just before the first pending trial."""
    session_id = original.session_id
    if where == "append":
        last_in_set = connection.execute(
            "SELECT MAX(seq) FROM trials WHERE session_id = ? AND set_number = ?",
            (session_id, original.set_number),
        ).fetchone()[0]
        return float(last_in_set) + 1.0
    pending = first_pending(connection, session_id)
    if pending is None:
        last = connection.execute(
            "SELECT MAX(seq) FROM trials WHERE session_id = ?", (session_id,)
        ).fetchone()[0]
        return float(last) + 1.0
    previous = connection.execute(
        "SELECT MAX(seq) FROM trials WHERE session_id = ? AND seq < ?", (session_id, pending.seq)
    ).fetchone()[0]
    low = float(previous) if previous is not None else pending.seq - 1.0
    return (low + pending.seq) / 2.0


def queue_attempt(
    connection: sqlite3.Connection, original: TrialRow, where: Literal["append", "next"]
) -> str:
    """Insert a fresh pending attempt of ``original``'s combination; returns its id."""
    attempt = TrialRow(
        trial_id=new_trial_id(),
        session_id=original.session_id,
        seq=seq_for(connection, original, where),
        set_number=original.set_number,
        combination=original.combination,
        params_json=original.params_json,
        status=TrialStatus.PENDING,
        repeat_of=original.trial_id,
    )
    insert_trials(connection, [attempt])
    return attempt.trial_id


# ------------------------------------------------------------------------------- ratings, notes


def rating_by_key(connection: sqlite3.Connection, key: str) -> RatingRow | None:
    row = connection.execute("SELECT * FROM ratings WHERE idempotency_key = ?", (key,)).fetchone()
    if row is None:
        return None
    return RatingRow(
        rating_id=int(row["rating_id"]),
        session_id=row["session_id"],
        trial_id=row["trial_id"],
        value=float(row["value"]),
        idempotency_key=row["idempotency_key"],
        actor=row["actor"],
        recorded_at=row["recorded_at"],
    )


def insert_rating(
    connection: sqlite3.Connection,
    session_id: str,
    trial_id: str,
    value: float,
    key: str,
    actor: str,
    at: str,
) -> int:
    cursor = connection.execute(
        "INSERT INTO ratings (session_id, trial_id, value, idempotency_key, actor, recorded_at)"
        " VALUES (?, ?, ?, ?, ?, ?)",
        (session_id, trial_id, value, key, actor, at),
    )
    return int(cursor.lastrowid or 0)


def insert_note(
    connection: sqlite3.Connection,
    session_id: str,
    trial_id: str | None,
    text: str,
    actor: str,
    at: str,
) -> Note:
    cursor = connection.execute(
        "INSERT INTO notes (session_id, trial_id, text, actor, at) VALUES (?, ?, ?, ?, ?)",
        (session_id, trial_id, text, actor, at),
    )
    return Note(
        note_id=int(cursor.lastrowid or 0), trial_id=trial_id, text=text, actor=actor, at=at
    )


def notes(connection: sqlite3.Connection, session_id: str) -> list[Note]:
    return [
        Note(
            note_id=int(row["note_id"]),
            trial_id=row["trial_id"],
            text=row["text"],
            actor=row["actor"],
            at=row["at"],
        )
        for row in connection.execute(
            "SELECT * FROM notes WHERE session_id = ? ORDER BY note_id", (session_id,)
        )
    ]


# ------------------------------------------------------------------------------- audit


def insert_audit(connection: sqlite3.Connection, entry: AuditEntry) -> None:
    """Append ``entry`` (its ``entry_id`` is ignored: the database numbers entries)."""
    connection.execute(
        "INSERT INTO audit (session_id, at, actor, action, trial_id, before_json, after_json,"
        " detail) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        (
            entry.session_id,
            entry.at,
            entry.actor,
            entry.action,
            entry.trial_id,
            json.dumps(entry.before, sort_keys=True),
            json.dumps(entry.after, sort_keys=True),
            entry.detail,
        ),
    )


def audit(connection: sqlite3.Connection, session_id: str) -> list[AuditEntry]:
    return [
        AuditEntry(
            entry_id=int(row["entry_id"]),
            session_id=row["session_id"],
            at=row["at"],
            actor=row["actor"],
            action=row["action"],
            trial_id=row["trial_id"],
            before=json.loads(row["before_json"]),
            after=json.loads(row["after_json"]),
            detail=row["detail"],
        )
        for row in connection.execute(
            "SELECT * FROM audit WHERE session_id = ? ORDER BY entry_id", (session_id,)
        )
    ]


# ------------------------------------------------------------------------------- telemetry


def telemetry_path(connection: sqlite3.Connection, trial_id: str) -> str | None:
    """The stored trace's path, relative to the data folder."""
    row = connection.execute(
        "SELECT path FROM telemetry WHERE trial_id = ?", (trial_id,)
    ).fetchone()
    return None if row is None else str(row["path"])


def insert_telemetry(
    connection: sqlite3.Connection, trial_id: str, path: str, rows: int, at: str
) -> None:
    connection.execute(
        "INSERT INTO telemetry (trial_id, path, row_count, saved_at) VALUES (?, ?, ?, ?)",
        (trial_id, path, rows, at),
    )


def insert_quality(connection: sqlite3.Connection, trial_id: str, quality: TrialQuality) -> None:
    connection.execute(
        f"INSERT INTO trial_quality (trial_id, {', '.join(QUALITY_FIELDS)})"
        " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        (trial_id, *(getattr(quality, name) for name in QUALITY_FIELDS)),
    )


def quality_of(row: Mapping[str, object] | sqlite3.Row) -> TrialQuality | None:
    """The ``q_*`` columns of a trial query row, or None when no quality was recorded."""
    if row["q_ticks"] is None:
        return None
    return TrialQuality(
        ticks=int(str(row["q_ticks"])),
        new_sample_fraction=float(str(row["q_new_sample_fraction"])),
        longest_gap_ms=float(str(row["q_longest_gap_ms"])),
        bad_frames=int(str(row["q_bad_frames"])),
        crc_errors=int(str(row["q_crc_errors"])),
        saturated_ticks=int(str(row["q_saturated_ticks"])),
        degraded=bool(int(str(row["q_degraded"]))),
    )


def _trial_query(with_quality: bool) -> str:
    quality = (
        ", ".join(f"q.{name} AS q_{name}" for name in QUALITY_FIELDS)
        if with_quality
        else ", ".join(f"NULL AS q_{name}" for name in QUALITY_FIELDS)
    )
    join = "LEFT JOIN trial_quality q ON q.trial_id = t.trial_id" if with_quality else ""
    return f"""
        SELECT t.*, r.value AS rating, r.recorded_at AS rating_time,
               (SELECT COUNT(*) FROM telemetry m WHERE m.trial_id = t.trial_id) AS has_telemetry,
               {quality}
        FROM trials t
        LEFT JOIN ratings r ON r.trial_id = t.trial_id
        {join}
        WHERE t.session_id = ?
        ORDER BY t.seq
    """


def _has_table(connection: sqlite3.Connection, name: str) -> bool:
    return (
        connection.execute(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (name,)
        ).fetchone()
        is not None
    )


def trial_records(connection: sqlite3.Connection, session_id: str) -> list[TrialRecord]:
    """The session's trials in run order, ranked (1-based) overall and within their set."""
    records: list[TrialRecord] = []
    per_set: dict[int, int] = {}
    # A read-only reader may open a database written before quality was recorded.
    query = _trial_query(_has_table(connection, "trial_quality"))
    for overall, row in enumerate(connection.execute(query, (session_id,)), start=1):
        trial_row = _trial(row)
        per_set[trial_row.set_number] = per_set.get(trial_row.set_number, 0) + 1
        records.append(
            TrialRecord(
                row=trial_row,
                overall_index=overall,
                index_in_set=per_set[trial_row.set_number],
                params={k: float(v) for k, v in json.loads(trial_row.params_json).items()},
                rating=None if row["rating"] is None else float(row["rating"]),
                rating_time=row["rating_time"],
                has_telemetry=bool(row["has_telemetry"]),
                quality=quality_of(row),
            )
        )
    return records
