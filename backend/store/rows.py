"""Reading trials as long-format rows: one row per trial, session constants repeated.

Used by the CSV export and by :func:`backend.store.public.read_ratings`, so both carry the same
columns (docs/interfaces.md, "Ratings CSV").
"""

from __future__ import annotations

import json
import sqlite3
from typing import Final

#: Export columns, in order. ``rating`` is empty when the trial was not rated.
EXPORT_COLUMNS: Final = (
    "participant",
    "session_id",
    "experiment",
    "experiment_version",
    "seed",
    "set",
    "index_in_set",
    "overall_index",
    "T_k",
    "T_smax",
    "J",
    "k_r",
    "rating",
    "rating_time",
    "trial_start",
    "trial_end",
    "status",
    "trial_id",
    "combination",
    "repeat_of",
    "reason",
)

TRIAL_QUERY: Final = """
    SELECT t.trial_id, t.session_id, t.seq, t.set_number, t.combination, t.params_json,
           t.status, t.repeat_of, t.started_at, t.ended_at, t.reason,
           r.value AS rating, r.recorded_at AS rating_time,
           (SELECT COUNT(*) FROM telemetry m WHERE m.trial_id = t.trial_id) AS has_telemetry
    FROM trials t LEFT JOIN ratings r ON r.trial_id = t.trial_id
    WHERE t.session_id = ?
    ORDER BY t.seq
"""


def trial_rows(connection: sqlite3.Connection, session_id: str) -> list[dict[str, object]]:
    """The session's trials in run order, with ``overall_index`` and ``index_in_set`` computed
    from the order (1-based)."""
    rows: list[dict[str, object]] = []
    per_set: dict[int, int] = {}
    for overall, row in enumerate(connection.execute(TRIAL_QUERY, (session_id,)), start=1):
        record = dict(row)
        set_number = int(row["set_number"])
        per_set[set_number] = per_set.get(set_number, 0) + 1
        record["overall_index"] = overall
        record["index_in_set"] = per_set[set_number]
        record["params"] = json.loads(row["params_json"])
        rows.append(record)
    return rows


def export_rows(connection: sqlite3.Connection, session_id: str) -> list[dict[str, object]]:
    """Long-format rows of one session, keyed by :data:`EXPORT_COLUMNS`."""
    session = connection.execute(
        "SELECT * FROM sessions WHERE session_id = ?", (session_id,)
    ).fetchone()
    if session is None:
        return []
    rows = []
    for trial in trial_rows(connection, session_id):
        params = trial["params"]
        assert isinstance(params, dict)
        rows.append(
            {
                "participant": session["participant"],
                "session_id": session_id,
                "experiment": session["experiment"],
                "experiment_version": session["experiment_version"],
                "seed": session["seed"],
                "set": trial["set_number"],
                "index_in_set": trial["index_in_set"],
                "overall_index": trial["overall_index"],
                "T_k": params["T_k"],
                "T_smax": params["T_smax"],
                "J": params["J"],
                "k_r": params["k_r"],
                "rating": trial["rating"],
                "rating_time": trial["rating_time"],
                "trial_start": trial["started_at"],
                "trial_end": trial["ended_at"],
                "status": trial["status"],
                "trial_id": trial["trial_id"],
                "combination": trial["combination"],
                "repeat_of": trial["repeat_of"],
                "reason": trial["reason"],
            }
        )
    return rows


def all_export_rows(connection: sqlite3.Connection) -> list[dict[str, object]]:
    """Rows of every session, sessions in creation order."""
    rows: list[dict[str, object]] = []
    for (session_id,) in connection.execute(
        "SELECT session_id FROM sessions ORDER BY created_at, session_id"
    ).fetchall():
        rows.extend(export_rows(connection, session_id))
    return rows
