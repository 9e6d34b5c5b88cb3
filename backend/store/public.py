"""The store's public read functions, for the analysis and the server.

The analysis must not import store internals; it reads ratings through :func:`read_ratings`,
which returns the same long-format rows as the CSV export (one per trial, session constants
repeated; columns :data:`EXPORT_COLUMNS`).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Final

import platformdirs

from backend.store.migrations import schema_version
from backend.store.rows import EXPORT_COLUMNS, all_export_rows

#: The database file name inside a data folder.
DB_FILENAME: Final = "crepitus.sqlite3"
APP_NAME: Final = "crepitus-lab"

__all__ = ["DB_FILENAME", "EXPORT_COLUMNS", "database_path", "default_data_dir", "read_ratings"]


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
    database = database_path(Path(path))
    if not database.is_file():
        raise FileNotFoundError(
            f"{path}: no crepitus database (expected a data folder containing {DB_FILENAME}, "
            "or the database file itself)"
        )
    connection = sqlite3.connect(f"{database.resolve().as_uri()}?mode=ro", uri=True)
    connection.row_factory = sqlite3.Row
    try:
        if schema_version(connection) == 0:
            return []
        return all_export_rows(connection)
    finally:
        connection.close()
