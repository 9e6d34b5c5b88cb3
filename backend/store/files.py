"""Files the store writes: never overwritten, always fsynced, and safe to open in a spreadsheet.

- :func:`create_unique` creates ``stem<suffix>`` (or ``stem_2<suffix>``, ``stem_3<suffix>``, …)
  in exclusive mode (``"x"``), so two exports racing cannot clobber each other, fills it and
  fsyncs it before returning. Every export (ratings CSV, trace CSV) goes through it.
- :func:`replace_durably` writes to a temporary name, fsyncs, renames and fsyncs the folder,
  so a crash leaves either the whole file or none (the stored ``.npz`` traces).
- :func:`csv_cell` neutralises spreadsheet formulas (OWASP "CSV injection"): a *text* cell that
  begins with ``= + - @``, a tab or a carriage return gets a leading single quote, so
  ``=HYPERLINK(…)``, ``+cmd|…``, ``@SUM(…)``, ``-2+3`` and ``"\\t=1+1"`` are shown as text. The
  decision is by type, not by content: numbers (``int``, ``float``; a negative angle or torque)
  are written as numbers and never quoted; booleans as ``true`` / ``false``; None as an empty
  cell. The database keeps the raw text; only exported cells are changed.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Final

_MAX_SUFFIX: Final = 10_000
#: First characters that make a spreadsheet read a cell as a formula (OWASP).
FORMULA_STARTS: Final = ("=", "+", "-", "@", "\t", "\r")


def create_unique(out_dir: Path, stem: str, suffix: str, write: Callable[[IO[str]], None]) -> Path:
    """Create ``out_dir/stem<suffix>`` (or ``stem_N<suffix>``) exclusively, fill it with
    ``write`` and fsync it; returns its path.

    Raises:
        FileExistsError: more than 10 000 files of that name exist already.
    """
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


def replace_durably(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` atomically and durably: temporary file, fsync, rename, fsync the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".partial")
    with open(temporary, "wb") as handle:
        write(handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)


def csv_cell(value: object) -> object:
    """One exported CSV cell: text neutralised against formulas, numbers kept as numbers."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return "'" + value if value.startswith(FORMULA_STARTS) else value
    return value


def write_csv(
    handle: IO[str], columns: Sequence[str], rows: Sequence[Mapping[str, object]]
) -> None:
    """The header ``columns``, then each row's cells in that order through :func:`csv_cell`
    (the ratings, answers and intervals CSVs)."""
    writer = csv.writer(handle)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([csv_cell(row[column]) for column in columns])
