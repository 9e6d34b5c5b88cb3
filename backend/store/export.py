"""Writing export files that are never overwritten.

Ratings: ``<participant>_<experiment>_<date>.csv`` (date of the session's creation, UTC); if the
name exists, ``_2``, ``_3``, … is appended. Files are created with exclusive mode (``"x"``), so
two exports racing cannot clobber each other.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

from backend.store.rows import EXPORT_COLUMNS

_MAX_SUFFIX = 10_000


def create_unique(out_dir: Path, stem: str, suffix: str, write: Callable[[IO[str]], None]) -> Path:
    """Create ``out_dir/stem<suffix>`` (or ``stem_N<suffix>``) exclusively and fill it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for number in range(1, _MAX_SUFFIX):
        name = f"{stem}{suffix}" if number == 1 else f"{stem}_{number}{suffix}"
        path = out_dir / name
        try:
            with open(path, "x", newline="", encoding="utf-8") as handle:
                write(handle)
                handle.flush()
                os.fsync(handle.fileno())
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"{out_dir}: more than {_MAX_SUFFIX} files named {stem}*{suffix}")


def _cell(value: object) -> object:
    return "" if value is None else value


def write_ratings_csv(handle: IO[str], rows: Sequence[dict[str, object]]) -> None:
    writer = csv.writer(handle)
    writer.writerow(EXPORT_COLUMNS)
    for row in rows:
        writer.writerow([_cell(row[column]) for column in EXPORT_COLUMNS])


def ratings_stem(participant: str, experiment: str, created_at: str) -> str:
    """``P01_crepitus_rating_2026-12-12``."""
    return f"{participant}_{experiment}_{created_at[:10]}"
