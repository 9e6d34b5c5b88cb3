"""SQL of what a trial accumulates: ratings, notes, the audit log, telemetry links and link
quality, and the trial records read for snapshots and exports. Typed rows, no commits (see
:mod:`backend.store.repository`).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from backend.model import render
from backend.model.params import StickSlipParams
from backend.model.trace import QUALITY_KEYS
from backend.store.repository import TrialRow, trial_from_row
from backend.study.errors import StudyError
from backend.study.snapshots import AuditEntry, Note, TrialQuality
from backend.study.states import TrialStatus

#: The quality fields, in the order of the ``trial_quality`` table and the export.
QUALITY_FIELDS: Final = QUALITY_KEYS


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
    and its 1-based ranks in the session's order.

    ``params`` are the paper model's symbols (empty for a composed model); ``model`` is the
    whole render model as :meth:`~backend.model.render.RenderModel.as_dict` gave it (for a
    trial stored before models were recorded, the crepitus-only model of ``params``).
    """

    row: TrialRow
    overall_index: int
    index_in_set: int
    params: dict[str, float]
    model: dict[str, Any]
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


def model_document(stored: str | None, params: Mapping[str, float]) -> dict[str, Any]:
    """A trial's render model document: its ``model_json``, or, for a trial stored before
    models were recorded (None), the crepitus-only model of its paper symbols."""
    if stored is not None:
        document: dict[str, Any] = json.loads(stored)
        return document
    return render.from_stick_slip(StickSlipParams.from_symbols(dict(params))).as_dict()


def trial_records(connection: sqlite3.Connection, session_id: str) -> list[TrialRecord]:
    """The session's trials in run order, ranked (1-based) overall and within their set."""
    records: list[TrialRecord] = []
    per_set: dict[int, int] = {}
    # A read-only reader may open a database written before quality was recorded.
    query = _trial_query(_has_table(connection, "trial_quality"))
    for overall, row in enumerate(connection.execute(query, (session_id,)), start=1):
        trial_row = trial_from_row(row)
        per_set[trial_row.set_number] = per_set.get(trial_row.set_number, 0) + 1
        params = {k: float(v) for k, v in json.loads(trial_row.params_json).items()}
        records.append(
            TrialRecord(
                row=trial_row,
                overall_index=overall,
                index_in_set=per_set[trial_row.set_number],
                params=params,
                model=model_document(trial_row.model_json, params),
                rating=None if row["rating"] is None else float(row["rating"]),
                rating_time=row["rating_time"],
                has_telemetry=bool(row["has_telemetry"]),
                quality=quality_of(row),
            )
        )
    return records


def require_no_telemetry(connection: sqlite3.Connection, trial_id: str) -> None:
    """Raises: StudyError if the trial's trace is stored already."""
    if telemetry_path(connection, trial_id) is not None:
        raise StudyError(
            f"telemetry of trial {trial_id} is already stored; a trial has one "
            "trace (a repeated attempt is a new trial)"
        )
