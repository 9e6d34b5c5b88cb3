"""The ratings CSV: one row per trial, in the columns of :data:`EXPORT_COLUMNS`.

Files are named ``<participant>_<experiment>_<date>.csv`` (the session's creation date, UTC) and
never overwritten (:func:`backend.store.files.create_unique`). Every cell goes through
:func:`backend.store.files.csv_cell`, so no text from a note or a reason reaches a spreadsheet
as a formula.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Mapping, Sequence
from pathlib import Path

from backend.store import records, repository
from backend.store.files import create_unique, write_csv
from backend.store.repository import SessionRow
from backend.store.rows import EXPORT_COLUMNS
from backend.study.errors import NotFound


def ratings_stem(participant: str, experiment: str, created_at: str) -> str:
    """``P01_crepitus_rating_2026-12-12``."""
    return f"{participant}_{experiment}_{created_at[:10]}"


def export_ratings(
    session: SessionRow, rows: Sequence[Mapping[str, object]], out_dir: Path
) -> Path:
    """Write the session's rows as ``<participant>_<experiment>_<date>.csv`` in ``out_dir``."""
    stem = ratings_stem(session.participant, session.experiment, session.created_at)
    return create_unique(out_dir, stem, ".csv", lambda h: write_csv(h, EXPORT_COLUMNS, rows))


def trace_export_name(connection: sqlite3.Connection, trial_id: str) -> tuple[str, str]:
    """The trace CSV's stem (``<ratings stem>_trial<NN>_<trial_id>``) and the stored trace's
    path.

    Raises:
        NotFound: no such trial, or no trace stored for it.
    """
    trial = repository.trial_by_id(connection, trial_id)
    if trial is None:
        raise NotFound(f"no trial {trial_id!r}")
    path = records.telemetry_path(connection, trial_id)
    if path is None:
        raise NotFound(f"no telemetry stored for trial {trial_id!r}")
    session = repository.session(connection, trial.session_id)
    overall = next(
        r.overall_index
        for r in records.trial_records(connection, trial.session_id)
        if r.row.trial_id == trial_id
    )
    stem = ratings_stem(session.participant, session.experiment, session.created_at)
    return f"{stem}_trial{overall:02d}_{trial_id}", path
