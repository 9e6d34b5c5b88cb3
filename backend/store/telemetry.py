"""Full-rate trial telemetry as ``.npz`` files next to the database.

Layout: ``<data dir>/traces/<session_id>/<trial_id>.npz`` (uncompressed NumPy archive, one array
per trace column), linked to its trial by a row in the ``telemetry`` table. A file is written to a
temporary name, fsynced and renamed, so a crash leaves either the whole file or none.
Uncompressed because ``np.savez_compressed`` of 60 000 rows costs several times longer than
the ~100 ms budget on a small VM; see ``benchmarks/store.py``.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from backend.model.trace import TRACE_DTYPES
from backend.study.errors import StudyError

#: Trace columns (docs/interfaces.md) and their stored dtypes, shared with the controller.
COLUMNS = TRACE_DTYPES

TRACES_DIR: Final = "traces"


def validate_columns(
    trial_id: str, columns: Mapping[str, npt.ArrayLike]
) -> dict[str, npt.NDArray[np.generic]]:
    """Check keys, shapes and lengths; return arrays cast to the stored dtypes.

    Raises:
        StudyError: a missing or unknown column, a non-1-D array or unequal lengths.
    """
    missing = [name for name in COLUMNS if name not in columns]
    unknown = sorted(set(columns) - set(COLUMNS))
    if missing or unknown:
        raise StudyError(
            f"telemetry for trial {trial_id}: missing {missing or 'none'}, unknown "
            f"{unknown or 'none'}; accepted columns: {', '.join(COLUMNS)}"
        )
    arrays: dict[str, npt.NDArray[np.generic]] = {}
    for name, dtype in COLUMNS.items():
        array = np.asarray(columns[name])
        if array.ndim != 1:
            raise StudyError(
                f"telemetry for trial {trial_id}: column {name} must be 1-D, got shape "
                f"{array.shape}"
            )
        arrays[name] = array.astype(dtype, copy=False)
    lengths = {name: len(array) for name, array in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise StudyError(
            f"telemetry for trial {trial_id}: columns must have equal lengths, got {lengths}"
        )
    return arrays


def trace_path(data_dir: Path, session_id: str, trial_id: str) -> Path:
    return data_dir / TRACES_DIR / session_id / f"{trial_id}.npz"


def write_trace(path: Path, arrays: Mapping[str, npt.NDArray[np.generic]]) -> None:
    """Write atomically and durably: temporary file, fsync, rename, fsync the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(".npz.partial")
    with open(temporary, "wb") as handle:
        np.savez(handle, allow_pickle=False, **arrays)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)


def read_trace(path: Path) -> dict[str, npt.NDArray[np.generic]]:
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name] for name in COLUMNS}


def write_trace_csv(path: Path, arrays: Mapping[str, npt.NDArray[np.generic]]) -> None:
    """CSV with a header row; ``phase`` as the words ``stick`` / ``slip``. Refuses to overwrite."""
    phase_words = np.where(np.asarray(arrays["phase"]) == 1, "stick", "slip").tolist()
    columns = [
        np.asarray(arrays[name]).tolist() if name != "phase" else phase_words for name in COLUMNS
    ]
    with open(path, "x", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(COLUMNS))
        writer.writerows(zip(*columns, strict=True))
