"""The ratings CSV: one row per trial, in the columns of :data:`EXPORT_COLUMNS`.

Files are named ``<participant>_<experiment>_<date>.csv`` (the session's creation date, UTC) and
never overwritten (:func:`backend.store.files.create_unique`). Every cell goes through
:func:`backend.store.files.csv_cell`, so no text from a note or a reason reaches a spreadsheet
as a formula.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from typing import IO

from backend.store.files import csv_cell
from backend.store.rows import EXPORT_COLUMNS


def write_ratings_csv(handle: IO[str], rows: Sequence[Mapping[str, object]]) -> None:
    writer = csv.writer(handle)
    writer.writerow(EXPORT_COLUMNS)
    for row in rows:
        writer.writerow([csv_cell(row[column]) for column in EXPORT_COLUMNS])


def ratings_stem(participant: str, experiment: str, created_at: str) -> str:
    """``P01_crepitus_rating_2026-12-12``."""
    return f"{participant}_{experiment}_{created_at[:10]}"
