"""The intervals CSV of a threshold session: one row per two-interval trial, with both stimuli,
their order and the answer (issue 14, item 3; docs/adaptive.md).

``crepitus export`` writes it next to the ratings CSV as
``<participant>_<experiment>_<date>_intervals.csv`` (never overwritten); the analysis reads the
same rows through :func:`backend.store.public.read_intervals`. The ratings CSV keeps one row per
trial too: its T_k … k_r are the comparison's, its ``rating`` the answer's value (1 first, 2
second). Columns :data:`INTERVAL_COLUMNS`; every cell through
:func:`backend.store.files.csv_cell`.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Final

from backend.model.params import SYMBOLS
from backend.store import repository, threshold
from backend.store.export import ratings_stem
from backend.store.files import create_unique, write_csv
from backend.store.rows import export_rows
from backend.study.adaptive.lab_threshold import chosen_of

INTERVAL_COLUMNS: Final = (
    "participant",
    "session_id",
    "experiment",
    "overall_index",
    "trial_id",
    "repeat_of",
    "status",
    "difference",
    "comparison_first",
    *(f"first_{s}" for s in SYMBOLS),
    *(f"second_{s}" for s in SYMBOLS),
    "interval_seconds",
    "pause_seconds",
    "answer",
    "correct",
    "rating_time",
)


def interval_rows(connection: sqlite3.Connection, session_id: str) -> list[dict[str, object]]:
    """The session's two-interval trials in run order ([] for any other session); ``answer``
    ("first" / "second") and ``correct`` (it named the comparison) are None unless answered."""
    intervals = threshold.session_intervals(connection, session_id)
    out: list[dict[str, object]] = []
    for row in export_rows(connection, session_id):
        found = intervals.get(str(row["trial_id"]))
        if found is None:
            continue
        rated = row["status"] == "rated" and row["rating"] is not None
        answer = chosen_of(float(str(row["rating"]))) if rated else None
        out.append({
            "participant": row["participant"], "session_id": row["session_id"],
            "experiment": row["experiment"], "overall_index": row["overall_index"],
            "trial_id": row["trial_id"], "repeat_of": row["repeat_of"], "status": row["status"],
            "difference": found.difference, "comparison_first": found.comparison_first,
            **{f"first_{s}": found.first[s] for s in SYMBOLS},
            **{f"second_{s}": found.second[s] for s in SYMBOLS},
            "interval_seconds": found.interval_seconds, "pause_seconds": found.pause_seconds,
            "answer": answer,
            "correct": None if answer is None else (answer == "first") == found.comparison_first,
            "rating_time": row["rating_time"],
        })  # fmt: skip
    return out


def all_interval_rows(connection: sqlite3.Connection) -> list[dict[str, object]]:
    """The rows of every session, sessions in creation order."""
    rows: list[dict[str, object]] = []
    for session_id in repository.session_ids(connection):
        rows.extend(interval_rows(connection, session_id))
    return rows


def export_intervals(
    connection: sqlite3.Connection, session_id: str, out_dir: Path
) -> Path | None:
    """Write the session's intervals CSV in ``out_dir``; None for a session without
    two-interval trials."""
    rows = interval_rows(connection, session_id)
    if not rows:
        return None
    session = repository.session(connection, session_id)
    stem = ratings_stem(session.participant, session.experiment, session.created_at)
    return create_unique(
        out_dir, f"{stem}_intervals", ".csv", lambda h: write_csv(h, INTERVAL_COLUMNS, rows)
    )
