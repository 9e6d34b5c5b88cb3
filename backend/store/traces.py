"""The trace store: full-rate trial telemetry as ``.npz`` files next to the database.

Layout: ``<data dir>/traces/<session_id>/<trial_id>.npz`` (uncompressed NumPy archive, one array
per trace column), linked to its trial by a row in the ``telemetry`` table (the service writes
that row). A file is written with :func:`backend.store.files.replace_durably` (temporary name,
fsync, rename, folder fsync), so a crash leaves either the whole file or none. Uncompressed
because ``np.savez_compressed`` of 60 000 rows costs several times the ~100 ms budget on a small
VM; see ``benchmarks/store.py``.

Columns: every column of :data:`REQUIRED_COLUMNS` (docs/interfaces.md, "Trace columns"), cast to
its dtype; any further 1-D numeric column (e.g. ``torque_commanded``) is stored as it comes, with
:data:`backend.model.trace.TRACE_DTYPES`'s dtype when it names one. Reading returns every column
of the file, required ones first, so traces written before a column existed still load.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Final

import numpy as np
import numpy.typing as npt

from backend.model.trace import TRACE_DTYPES
from backend.store.files import create_unique, csv_cell, replace_durably
from backend.study.errors import StudyError

Arrays = dict[str, npt.NDArray[np.generic]]

#: Columns every trace must have, with their stored dtypes.
REQUIRED_COLUMNS: Final = {
    name: TRACE_DTYPES[name]
    for name in ("t", "phi", "phi_dot", "theta", "torque", "command", "phase", "flags")
}
TRACES_DIR: Final = "traces"
_NAME = re.compile(r"[a-z][a-z0-9_]{0,63}")


def validate_columns(trial_id: str, columns: Mapping[str, npt.ArrayLike]) -> Arrays:
    """Check names, shapes and lengths; return arrays cast to their stored dtypes.

    Raises:
        StudyError: a missing required column, a badly named or non-numeric extra column, a
            non-1-D array or unequal lengths.
    """
    where = f"telemetry for trial {trial_id}"
    missing = [name for name in REQUIRED_COLUMNS if name not in columns]
    badly_named = sorted(name for name in columns if not _NAME.fullmatch(str(name)))
    if missing or badly_named:
        raise StudyError(
            f"{where}: missing {missing or 'none'}, badly named {badly_named or 'none'}; "
            f"required columns: {', '.join(REQUIRED_COLUMNS)}; extra columns need lower-case "
            "names of letters, digits and '_'"
        )
    ordered = [*REQUIRED_COLUMNS, *(name for name in columns if name not in REQUIRED_COLUMNS)]
    arrays: Arrays = {}
    for name in ordered:
        array = np.asarray(columns[name])
        if array.ndim != 1:
            raise StudyError(f"{where}: column {name} must be 1-D, got shape {array.shape}")
        if not (np.issubdtype(array.dtype, np.number) or array.dtype == np.bool_):
            raise StudyError(f"{where}: column {name} must be numeric, got {array.dtype}")
        dtype = TRACE_DTYPES.get(name)
        arrays[name] = array if dtype is None else array.astype(dtype, copy=False)
    lengths = {name: len(array) for name, array in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise StudyError(f"{where}: columns must have equal lengths, got {lengths}")
    return arrays


def write_trace(path: Path, arrays: Mapping[str, npt.NDArray[np.generic]]) -> None:
    """Write ``arrays`` to ``path`` atomically and durably."""
    replace_durably(path, lambda handle: np.savez(handle, allow_pickle=False, **arrays))


def read_trace(path: Path) -> Arrays:
    """Every column of a stored trace: required columns first, then the file's others."""
    with np.load(path, allow_pickle=False) as archive:
        names = [
            *(n for n in REQUIRED_COLUMNS if n in archive.files),
            *(n for n in archive.files if n not in REQUIRED_COLUMNS),
        ]
        return {name: archive[name] for name in names}


def _csv_column(name: str, array: npt.NDArray[np.generic]) -> list[object]:
    if name == "phase":
        words = np.where(array == 1, "stick", "slip").tolist()
        return [csv_cell(word) for word in words]
    values: list[object] = array.tolist()
    if array.dtype == np.bool_:
        return [csv_cell(value) for value in values]
    return values  # numbers stay numbers (a negative angle is not a formula)


def write_trace_csv(handle: IO[str], arrays: Mapping[str, npt.NDArray[np.generic]]) -> None:
    """CSV with a header row; ``phase`` as the words ``stick`` / ``slip``. Every column is
    numeric (see :func:`validate_columns`), so only words pass through
    :func:`~backend.store.files.csv_cell`."""
    columns = [_csv_column(name, np.asarray(array)) for name, array in arrays.items()]
    writer = csv.writer(handle)
    writer.writerow(list(arrays))
    writer.writerows(zip(*columns, strict=True))


class TraceStore:
    """Trace files under ``data_dir``; paths handed out are relative to it."""

    def __init__(self, data_dir: Path) -> None:
        self._data_dir = Path(data_dir)

    def relative_path(self, session_id: str, trial_id: str) -> str:
        return f"{TRACES_DIR}/{session_id}/{trial_id}.npz"

    def save(self, session_id: str, trial_id: str, arrays: Arrays) -> str:
        """Write a validated trace (:func:`validate_columns`); returns its relative path."""
        relative = self.relative_path(session_id, trial_id)
        write_trace(self._data_dir / relative, arrays)
        return relative

    def written(self, session_id: str, trial_id: str) -> tuple[str, int] | None:
        """A complete trace file of the trial on disk (linked or not): its relative path and
        row count, or None. A file that does not load is left alone."""
        relative = self.relative_path(session_id, trial_id)
        if not (self._data_dir / relative).is_file():
            return None
        try:
            return relative, len(self.load(relative)["t"])
        except (OSError, ValueError, KeyError):
            return None

    def load(self, relative: str) -> Arrays:
        return read_trace(self._data_dir / relative)

    def export_csv(self, relative: str, out_dir: Path, stem: str) -> Path:
        """Write the trace as ``out_dir/<stem>.csv`` (``_2``, ``_3``, … if taken)."""
        arrays = self.load(relative)
        return create_unique(out_dir, stem, ".csv", lambda handle: write_trace_csv(handle, arrays))
