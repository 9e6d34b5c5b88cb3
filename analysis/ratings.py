"""Loading and validating long-format ratings (one row per trial).

The contract (docs/interfaces.md): at least ``participant, set, T_k, T_smax, J, k_r, rating``.
When a ``status`` column is present only ``rated`` rows with a rating count; every excluded row
is counted by reason, and a participant left without any usable rating is listed, never dropped
silently. With ``exclude_degraded``, rated rows whose ``degraded`` column (the export's link
quality flag) is true are excluded too, counted as ``"degraded link"``. Rows of a store export
whose trial rendered another render model than the paper's crepitus (a preset or a composed
model: empty parameter columns beside a ``model`` column) are excluded and counted, so a data
folder that also holds symptom-library sessions still gives the paper analysis. Parameter
columns carry the paper symbols: T_k and T_smax in N·m, J in kg·m², k_r in N·m/rad. Ratings are
on the paper's 1–3 scale (decimals allowed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from analysis.errors import AnalysisInputError

PARAMETER_COLUMNS: Final = ("T_k", "T_smax", "J", "k_r")
REQUIRED_COLUMNS: Final = ("participant", "set", *PARAMETER_COLUMNS, "rating")
RATING_MIN: Final = 1.0
RATING_MAX: Final = 3.0
STORE_SUFFIXES: Final = frozenset({".db", ".sqlite", ".sqlite3"})
#: The excluded-rows reason of trials whose render model is not the paper's crepitus (a preset
#: or a composed model: the export's T_k, T_smax, J, k_r are empty and its ``model`` says what).
COMPOSED_REASON: Final = "not the paper's crepitus model"
#: The excluded-rows reason of trials flagged for a degraded device link.
DEGRADED_REASON: Final = "degraded link"
_TRUE_WORDS: Final = frozenset({"true", "1", "1.0", "yes"})
_FALSE_WORDS: Final = frozenset({"false", "0", "0.0", "no", "", "<na>", "nan", "none"})


@dataclass(frozen=True)
class Ratings:
    """Validated ratings ready for analysis.

    Attributes:
        frame: one row per usable rating with columns ``participant`` (str), ``set`` (int),
            the parameter columns (float) and ``rating`` (float, 1–3).
        source: where the rows came from (file or folder name), for the report.
        n_rows_read: rows in the input before exclusions.
        excluded: excluded row count by reason (e.g. ``"status voided"``).
        participants_without_ratings: participants present in the input with no usable rating.
        degraded_excluded: rated trials left out for a degraded link; None when not asked to.
    """

    frame: pd.DataFrame
    source: str
    n_rows_read: int
    excluded: Mapping[str, int] = field(default_factory=dict)
    participants_without_ratings: tuple[str, ...] = ()
    degraded_excluded: int | None = None

    @property
    def participants(self) -> list[str]:
        """Participant identifiers in first-seen order."""
        return list(dict.fromkeys(self.frame["participant"].tolist()))


def load_ratings(path: Path, exclude_degraded: bool = False) -> Ratings:
    """Read a ratings CSV, a data folder or a database file.

    Args:
        exclude_degraded: leave out trials the export flags ``degraded`` (see
            :func:`validate_frame`).

    Raises:
        AnalysisInputError: the path does not exist, is empty, or its rows break the contract.
    """
    if not path.exists():
        raise AnalysisInputError(f"{path}: no such file or folder (expected a ratings CSV, "
                                 "a data folder or a database)")
    if is_store(path):
        return _load_store(path, exclude_degraded)
    return _load_csv(path, exclude_degraded)


def is_store(path: Path) -> bool:
    """True for the project's data folder or database file (read through backend.store)."""
    return path.is_dir() or path.suffix.lower() in STORE_SUFFIXES


def _load_csv(path: Path, exclude_degraded: bool) -> Ratings:
    try:
        frame = pd.read_csv(path, dtype={"participant": str, "status": str}, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise AnalysisInputError(f"{path}: the file is empty (expected a ratings CSV with a "
                                 f"header row: {', '.join(REQUIRED_COLUMNS)})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise AnalysisInputError(f"{path}: not a readable CSV file ({first_line})") from None
    return validate_frame(frame, source=str(path), exclude_degraded=exclude_degraded)


def _load_store(path: Path, exclude_degraded: bool) -> Ratings:
    try:
        from backend.store.public import read_ratings
    except ImportError:
        raise AnalysisInputError(f"{path}: reading a data folder or database needs "
                                 "backend.store.public, which is not available") from None
    try:
        rows = read_ratings(path)
    except (OSError, ValueError, LookupError) as error:
        raise AnalysisInputError(f"{path}: could not read the store ({error})") from None
    return validate_frame(pd.DataFrame(rows), source=str(path), exclude_degraded=exclude_degraded)


def validate_frame(frame: pd.DataFrame, source: str, exclude_degraded: bool = False) -> Ratings:
    """Check the contract and return the usable rows.

    Args:
        exclude_degraded: also exclude rated rows whose ``degraded`` column is true (``true`` /
            ``1``; empty means no quality was recorded, which is kept), counted as
            :data:`DEGRADED_REASON`.

    Raises:
        AnalysisInputError: missing columns (``degraded`` too, when asked to exclude by it), no
            rows, a non-numeric parameter or set, a rating that is not a number or lies outside
            1–3, a ``degraded`` value that is not true/false.
    """
    frame = frame.rename(columns=lambda name: str(name).strip())
    missing = [name for name in REQUIRED_COLUMNS if name not in frame.columns]
    if missing:
        raise AnalysisInputError(
            f"{source}: missing column(s) {', '.join(missing)}; a ratings table needs "
            f"{', '.join(REQUIRED_COLUMNS)}"
        )
    n_rows_read = len(frame)
    if n_rows_read == 0:
        raise AnalysisInputError(f"{source}: the table has a header but no rows")
    participant = frame["participant"].astype("string").str.strip()
    if bool(participant.isna().any()) or bool((participant == "").any()):
        rows = _row_numbers(participant.isna() | (participant == ""))
        raise AnalysisInputError(f"{source}: empty participant in row(s) {rows}")
    all_participants = list(dict.fromkeys(participant.tolist()))
    keep, excluded, degraded_excluded = _by_status(frame, source, exclude_degraded)
    composed = keep & _composed(frame)
    if bool(composed.any()):
        excluded[COMPOSED_REASON] = int(composed.sum())
        keep &= ~composed
    rating_text = frame["rating"]
    rating = pd.to_numeric(rating_text, errors="coerce")
    blank = rating_text.isna() | (rating_text.astype("string").str.strip() == "")
    not_numeric = rating.isna() & ~blank & keep
    if bool(not_numeric.any()):
        raise AnalysisInputError(
            f"{source}: column rating holds non-numeric value(s) in row(s) "
            f"{_row_numbers(not_numeric)}; ratings are numbers from {RATING_MIN:g} to "
            f"{RATING_MAX:g}"
        )
    no_rating = blank & keep
    if bool(no_rating.any()):
        excluded["no rating"] = int(no_rating.sum())
        keep &= ~no_rating
    out_of_range = keep & ((rating < RATING_MIN) | (rating > RATING_MAX))
    if bool(out_of_range.any()):
        raise AnalysisInputError(
            f"{source}: rating out of range in row(s) {_row_numbers(out_of_range)} "
            f"(got {_examples(rating[out_of_range])}); accepted: {RATING_MIN:g} to {RATING_MAX:g}"
        )
    columns: dict[str, object] = {"participant": participant[keep].to_numpy(dtype=object)}
    set_number = _numeric_column(frame, "set", keep, source)
    if bool((set_number != np.round(set_number)).any()):
        raise AnalysisInputError(f"{source}: column set must hold whole numbers (1, 2, ...)")
    columns["set"] = set_number.astype(np.int64)
    for name in PARAMETER_COLUMNS:
        columns[name] = _numeric_column(frame, name, keep, source)
    columns["rating"] = rating[keep].to_numpy(dtype=np.float64)
    usable = pd.DataFrame(columns)
    if usable.empty:
        raise AnalysisInputError(
            f"{source}: no usable ratings ({_describe(excluded)}); only rows with status "
            "'rated' and a rating count"
        )
    rated = set(usable["participant"].tolist())
    without = tuple(p for p in all_participants if p not in rated)
    return Ratings(usable, source, n_rows_read, excluded, without, degraded_excluded)


def _by_status(
    frame: pd.DataFrame, source: str, exclude_degraded: bool
) -> tuple[pd.Series, dict[str, int], int | None]:
    """Rows to keep by ``status`` (and ``degraded``), the excluded counts by reason, and the
    count left out for a degraded link (None when not asked to)."""
    excluded: dict[str, int] = {}
    keep = pd.Series(True, index=frame.index)
    if "status" in frame.columns:
        status = frame["status"].astype("string").str.strip().str.lower().fillna("(empty)")
        for value, count in status[status != "rated"].value_counts().items():
            excluded[f"status {value}"] = int(count)
        keep &= status == "rated"
    degraded_excluded = None
    if exclude_degraded:
        degraded = keep & _degraded(frame, source)
        degraded_excluded = int(degraded.sum())
        if degraded_excluded:
            excluded[DEGRADED_REASON] = degraded_excluded
        keep &= ~degraded
    return keep, excluded, degraded_excluded


def _composed(frame: pd.DataFrame) -> pd.Series:
    """Rows of a store export (it has a ``model`` column) whose trial rendered a render model
    other than the paper's crepitus: all four parameter columns are empty."""
    if "model" not in frame.columns:
        return pd.Series(False, index=frame.index)
    values = frame[list(PARAMETER_COLUMNS)].apply(pd.to_numeric, errors="coerce")
    empty: pd.Series = values.isna().all(axis=1)
    return empty


def _degraded(frame: pd.DataFrame, source: str) -> pd.Series:
    """The ``degraded`` column as booleans (the CSV's ``true`` / ``false`` or the store's bool)."""
    if "degraded" not in frame.columns:
        raise AnalysisInputError(
            f"{source}: excluding degraded trials needs a 'degraded' column (the link-quality "
            "flag of crepitus exports); this table has none"
        )
    words = frame["degraded"].astype("string").str.strip().str.lower().fillna("")
    unknown = ~(words.isin(_TRUE_WORDS) | words.isin(_FALSE_WORDS))
    if bool(unknown.any()):
        raise AnalysisInputError(
            f"{source}: column degraded holds {_examples(frame['degraded'][unknown])} in row(s) "
            f"{_row_numbers(unknown)}; accepted: true, false or empty"
        )
    return words.isin(_TRUE_WORDS)


def _numeric_column(frame: pd.DataFrame, name: str, keep: pd.Series, source: str) -> np.ndarray:
    values = pd.to_numeric(frame[name], errors="coerce")
    bad = keep & values.isna()
    if bool(bad.any()):
        raise AnalysisInputError(
            f"{source}: column {name} must be numeric; row(s) {_row_numbers(bad)} hold "
            f"{_examples(frame[name][bad])}"
        )
    result: np.ndarray = values[keep].to_numpy(dtype=np.float64)
    return result


def combine(ratings: Sequence[Ratings], source: str) -> Ratings:
    """Concatenate several inputs (e.g. one export file per participant) into one."""
    frame = pd.concat([r.frame for r in ratings], ignore_index=True)
    excluded: dict[str, int] = {}
    for r in ratings:
        for reason, count in r.excluded.items():
            excluded[reason] = excluded.get(reason, 0) + count
    rated = set(frame["participant"].tolist())
    without = tuple(dict.fromkeys(
        p for r in ratings for p in r.participants_without_ratings if p not in rated
    ))
    counts = [r.degraded_excluded for r in ratings if r.degraded_excluded is not None]
    degraded = sum(counts) if counts else None
    return Ratings(
        frame, source, sum(r.n_rows_read for r in ratings), excluded, without, degraded
    )


def _row_numbers(mask: pd.Series, limit: int = 5) -> str:
    """File row numbers (header = row 1) of the first few True entries."""
    positions = np.flatnonzero(mask.to_numpy(dtype=bool)) + 2
    shown = ", ".join(str(p) for p in positions[:limit])
    return shown + (f" and {len(positions) - limit} more" if len(positions) > limit else "")


def _examples(values: pd.Series, limit: int = 3) -> str:
    shown = [repr(v) for v in values.tolist()[:limit]]
    return ", ".join(shown) + (", ..." if len(values) > limit else "")


def _describe(excluded: Mapping[str, int]) -> str:
    if not excluded:
        return "no rows excluded"
    return "excluded: " + ", ".join(f"{count} {reason}" for reason, count in excluded.items())
