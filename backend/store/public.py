"""The store's public read functions, for the analysis and the server.

The analysis must not import store internals; it reads ratings through :func:`read_ratings`,
which returns the same long-format rows as the CSV export (one per trial, session constants
repeated; columns :data:`EXPORT_COLUMNS`).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
import platformdirs

from backend.store import adaptive
from backend.store.answer_rows import ANSWER_COLUMNS, all_answer_rows
from backend.store.interval_rows import INTERVAL_COLUMNS, all_interval_rows
from backend.store.migrations import schema_version
from backend.store.rows import EXPORT_COLUMNS, all_export_rows
from backend.store.traces import read_trace
from backend.study.adaptive.export import AdaptiveRecord

#: The database file name inside a data folder.
DB_FILENAME: Final = "crepitus.sqlite3"
APP_NAME: Final = "crepitus-lab"

__all__ = [
    "ANSWER_COLUMNS",
    "DB_FILENAME",
    "EXPORT_COLUMNS",
    "INTERVAL_COLUMNS",
    "StoredTrace",
    "database_path",
    "default_data_dir",
    "read_adaptive",
    "read_answers",
    "read_intervals",
    "read_ratings",
    "read_traces",
]


def default_data_dir() -> Path:
    """The per-user data folder (``platformdirs.user_data_dir("crepitus-lab")``), shared by the
    server and ``crepitus export``."""
    return Path(platformdirs.user_data_dir(APP_NAME))


def database_path(path: Path) -> Path:
    """``path`` itself if it is a file, else ``path / DB_FILENAME``."""
    return path if path.is_file() else path / DB_FILENAME


def read_ratings(path: Path) -> list[dict[str, object]]:
    """Every trial of every session as a long-format row, from a data folder or database file.

    Rows carry ``participant, session_id, experiment, experiment_version, seed, set,
    index_in_set, overall_index, T_k, T_smax, J, k_r, rating, rating_time, trial_start,
    trial_end, status, …``; ``rating`` is None unless rated. Filter ``status == "rated"`` for
    analysis. Opens the database read-only and never migrates it.

    Raises:
        FileNotFoundError: no database at ``path``.
    """
    connection = _open_read_only(Path(path))
    try:
        if schema_version(connection) == 0:
            return []
        return all_export_rows(connection)
    finally:
        connection.close()


def read_adaptive(path: Path) -> list[AdaptiveRecord]:
    """Every adaptive session's chooser state (design and answers in order), from a data folder
    or database file, oldest first; [] when there is none. Opens the database read-only.

    Raises:
        FileNotFoundError: no database at ``path``.
    """
    connection = _open_read_only(Path(path))
    try:
        if schema_version(connection) == 0 or not _has_table(connection, "adaptive_state"):
            return []
        return [AdaptiveRecord(*row) for row in adaptive.all_states(connection)]
    finally:
        connection.close()


def read_intervals(path: Path) -> list[dict[str, object]]:
    """Every two-interval (threshold) trial of every session, from a data folder or database
    file: the columns of the intervals CSV (:data:`INTERVAL_COLUMNS`: both stimuli, their
    order, the answer). Opens the database read-only; a database without them gives [].

    Raises:
        FileNotFoundError: no database at ``path``.
    """
    connection = _open_read_only(Path(path))
    try:
        if schema_version(connection) == 0 or not _has_table(connection, "trial_intervals"):
            return []
        return all_interval_rows(connection)
    finally:
        connection.close()


def read_answers(path: Path) -> list[dict[str, object]]:
    """Every answer of every training session as a long-format row, from a data folder or
    database file: the columns of the answers CSV (:data:`ANSWER_COLUMNS`, docs/analysis.md).
    Opens the database read-only and never migrates it; a database without answers gives [].

    Raises:
        FileNotFoundError: no database at ``path``.
    """
    connection = _open_read_only(Path(path))
    try:
        if not _has_table(connection, "answers"):
            return []
        return all_answer_rows(connection)
    finally:
        connection.close()


def _has_table(connection: sqlite3.Connection, name: str) -> bool:
    found = connection.execute(
        "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (name,)
    ).fetchone()
    return found is not None


@dataclass(frozen=True)
class StoredTrace:
    """One trial's full-rate telemetry with what identifies it.

    ``params`` is keyed by paper symbol (T_k, T_smax, J, k_r); ``columns`` holds the trace
    columns of docs/interfaces.md (t [s], phi [rad], phi_dot [rad/s], theta [rad], torque [N·m],
    command [A], phase 1 = stick / 0 = slip, flags).
    """

    trial_id: str
    participant: str
    set_number: int
    status: str
    params: dict[str, float]
    columns: dict[str, npt.NDArray[np.generic]]


def read_traces(path: Path, trial_ids: Sequence[str] | None = None) -> list[StoredTrace]:
    """Stored traces from a data folder or database file, oldest first.

    Args:
        path: the data folder, or the database file inside it.
        trial_ids: only these trials, in this order; None: every trial with telemetry.

    Raises:
        FileNotFoundError: no database at ``path``, or a requested trial has no stored trace
            (the message names it and says which trials have one).
    """
    database = database_path(Path(path))
    connection = _open_read_only(Path(path))
    try:
        if schema_version(connection) == 0:
            rows: list[sqlite3.Row] = []
        else:
            rows = connection.execute(
                """SELECT t.trial_id, s.participant, t.set_number, t.status, t.params_json,
                          m.path
                     FROM telemetry m
                     JOIN trials t ON t.trial_id = m.trial_id
                     JOIN sessions s ON s.session_id = t.session_id
                    ORDER BY m.saved_at, t.trial_id"""
            ).fetchall()
    finally:
        connection.close()
    by_id = {row["trial_id"]: row for row in rows}
    if trial_ids is None:
        chosen = rows
    else:
        missing = [trial_id for trial_id in trial_ids if trial_id not in by_id]
        if missing:
            known = ", ".join(list(by_id)[:10]) or "none"
            raise FileNotFoundError(
                f"{path}: no stored trace for trial(s) {', '.join(missing)} "
                f"(trials with a trace: {known}{', …' if len(by_id) > 10 else ''})"
            )
        chosen = [by_id[trial_id] for trial_id in trial_ids]
    return [
        StoredTrace(
            trial_id=row["trial_id"],
            participant=row["participant"],
            set_number=int(row["set_number"]),
            status=row["status"],
            params={k: float(v) for k, v in json.loads(row["params_json"]).items()},
            columns=read_trace(database.parent / row["path"]),
        )
        for row in chosen
    ]


def _open_read_only(path: Path) -> sqlite3.Connection:
    database = database_path(path)
    if not database.is_file():
        raise FileNotFoundError(
            f"{path}: no crepitus database (expected a data folder containing {DB_FILENAME}, "
            "or the database file itself)"
        )
    connection = sqlite3.connect(f"{database.resolve().as_uri()}?mode=ro", uri=True)
    connection.row_factory = sqlite3.Row
    return connection
