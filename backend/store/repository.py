"""SQL of the store's sessions and trials, one helper per statement, returning typed rows.

Every helper takes the connection; none commits (the caller holds the transaction, see
:func:`backend.store.database.write_transaction`). Rows come back as frozen dataclasses, never
as ``sqlite3.Row`` or ``dict[str, object]``. Ratings, notes, audit, telemetry links, link
quality and the trial records read for snapshots and exports are in :mod:`backend.store.records`.
"""

from __future__ import annotations

import json
import secrets
import sqlite3
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

from backend.model.render import RenderModel
from backend.study.errors import NotFound
from backend.study.states import SessionState, TrialStatus
from backend.study.trials import PlannedTrial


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
    """One trial attempt; ``seq`` orders the session (set s, position i → s·10⁶ + i).

    ``params_json`` holds the paper model's symbols (``{}`` when the trial renders a composed
    model); ``model_json`` the whole render model (:meth:`RenderModel.as_dict`), None for a
    trial stored before models were recorded (it rendered the crepitus-only model of
    ``params_json``).
    """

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
    model_json: str | None = None


def new_trial_id() -> str:
    return "t" + secrets.token_hex(8)


def params_json(symbols: Mapping[str, float]) -> str:
    """A trial's parameters as stored (keyed by paper symbol)."""
    return json.dumps(dict(symbols))


def model_json(model: RenderModel) -> str:
    """A trial's render model as stored: :meth:`RenderModel.as_dict` as JSON."""
    return json.dumps(model.as_dict(), sort_keys=True)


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


def rated_in_commit_order(
    connection: sqlite3.Connection, session_id: str
) -> list[tuple[str, str, float]]:
    """(trial_id, params_json, rating) of the session's rated trials, in the order the ratings
    committed (an adaptive chooser's history)."""
    rows = connection.execute(
        "SELECT t.trial_id, t.params_json, r.value FROM ratings r"
        " JOIN trials t ON t.trial_id = r.trial_id"
        " WHERE r.session_id = ? AND t.status = ? ORDER BY r.rating_id",
        (session_id, TrialStatus.RATED),
    ).fetchall()
    return [(str(row[0]), str(row[1]), float(row[2])) for row in rows]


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


def trial_from_row(row: sqlite3.Row) -> TrialRow:
    columns = row.keys()  # a read-only reader may open a database without model_json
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
        model_json=row["model_json"] if "model_json" in columns else None,
    )


def _one_trial(
    connection: sqlite3.Connection, sql: str, args: tuple[object, ...]
) -> TrialRow | None:
    row = connection.execute(sql, args).fetchone()
    return None if row is None else trial_from_row(row)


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
        " status, repeat_of, model_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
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
                r.model_json,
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
    return [trial_from_row(row) for row in rows]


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
        model_json=original.model_json,
    )
    insert_trials(connection, [attempt])
    return attempt.trial_id


#: Gap between sets in the ``seq`` ordering key (set s, position i → s·10⁶ + i).
SET_STRIDE: Final = 1_000_000.0


def planned_rows(session_id: str, planned: Sequence[PlannedTrial]) -> list[TrialRow]:
    """The stored rows of a new session's trial list, all pending."""
    return [
        TrialRow(
            trial_id=new_trial_id(),
            session_id=session_id,
            seq=trial.set_number * SET_STRIDE + trial.index_in_set,
            set_number=trial.set_number,
            combination=trial.combination,
            params_json=params_json(trial.params.as_symbols() if trial.params else {}),
            status=TrialStatus.PENDING,
            model_json=model_json(trial.model),
        )
        for trial in planned
    ]
