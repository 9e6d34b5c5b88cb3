"""The factorial layout of a rating study: factors, levels, combinations and cell means.

A *combination* is one setting of the factors (e.g. T_k, T_smax, J); a *cell* is one
participant × combination, whose value is that participant's mean over the sets (the paper
averages its two sets). Combinations are ordered as the product of the sorted levels, the last
factor varying fastest.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.errors import AnalysisInputError
from analysis.ratings import PARAMETER_COLUMNS


@dataclass(frozen=True)
class Layout:
    """Factors, their sorted levels and the participant × combination table.

    Attributes:
        factors: factor names in the order terms are named (e.g. ``("T_k", "T_smax", "J")``).
        levels: sorted distinct values of each factor.
        participants: participant identifiers, first-seen order.
        cell_means: array (participants × combinations) of each participant's mean rating over
            the sets; NaN where the participant has no rating for the combination.
        cell_sets: array (participants × combinations) of how many ratings each cell averages.
    """

    factors: tuple[str, ...]
    levels: tuple[tuple[float, ...], ...]
    participants: tuple[str, ...]
    cell_means: np.ndarray
    cell_sets: np.ndarray

    @property
    def combinations(self) -> list[tuple[float, ...]]:
        """Every combination of levels, last factor fastest."""
        return list(itertools.product(*self.levels))

    @property
    def n_levels(self) -> tuple[int, ...]:
        return tuple(len(levels) for levels in self.levels)

    def combination_codes(self) -> np.ndarray:
        """Integer level codes (combinations × factors)."""
        return np.array(list(itertools.product(*(range(n) for n in self.n_levels))),
                        dtype=np.int64).reshape(-1, len(self.factors))

    def params(self, combination: int) -> dict[str, float]:
        """The factor values of combination number ``combination``."""
        return dict(zip(self.factors, self.combinations[combination], strict=True))

    def cell_frame(self) -> pd.DataFrame:
        """Long table of the observed cells: participant, factors, rating (mean of sets), n."""
        codes = self.combination_codes()
        rows_p, rows_c = np.nonzero(~np.isnan(self.cell_means))
        data: dict[str, object] = {"participant": np.array(self.participants, dtype=object)[rows_p]}
        for column, name in enumerate(self.factors):
            data[name] = np.asarray(self.levels[column])[codes[rows_c, column]]
        data["rating"] = self.cell_means[rows_p, rows_c]
        data["n_sets"] = self.cell_sets[rows_p, rows_c]
        return pd.DataFrame(data)


def default_factors(frame: pd.DataFrame) -> tuple[str, ...]:
    """The parameter columns that take more than one value."""
    varying = tuple(name for name in PARAMETER_COLUMNS if frame[name].nunique() > 1)
    if not varying:
        raise AnalysisInputError(
            f"none of the parameter columns {', '.join(PARAMETER_COLUMNS)} varies; "
            "there is no factor to analyse"
        )
    return varying


def check_factors(frame: pd.DataFrame, factors: Sequence[str]) -> tuple[str, ...]:
    """Validate a user's factor list against the table.

    Raises:
        AnalysisInputError: unknown, repeated, non-numeric or constant factor.
    """
    if not factors:
        raise AnalysisInputError("the factor list is empty; give e.g. --factors T_k,T_smax,J")
    if len(set(factors)) != len(factors):
        raise AnalysisInputError(f"factor listed twice in {','.join(factors)}")
    for name in factors:
        if name not in frame.columns or name in ("participant", "rating", "set"):
            allowed = ", ".join(c for c in frame.columns if c not in ("participant", "rating"))
            raise AnalysisInputError(f"unknown factor {name!r}; columns available: {allowed}")
        if not pd.api.types.is_numeric_dtype(frame[name]):
            raise AnalysisInputError(f"factor {name!r} must be numeric (a model parameter)")
        if frame[name].nunique() < 2:
            raise AnalysisInputError(
                f"factor {name!r} takes a single value ({frame[name].iloc[0]:g}); a factor needs "
                "at least two levels"
            )
    return tuple(factors)


def build_layout(frame: pd.DataFrame, factors: Sequence[str]) -> Layout:
    """Average each participant's ratings per combination (over sets and repeated ratings)."""
    factors = tuple(factors)
    levels = tuple(tuple(float(v) for v in sorted(frame[name].unique())) for name in factors)
    participants = tuple(dict.fromkeys(frame["participant"].tolist()))
    means, counts = _cell_average(frame, factors, levels, participants)
    return Layout(factors, levels, participants, means, counts)


def set_cell_means(frame: pd.DataFrame, layout: Layout) -> dict[int, np.ndarray]:
    """Set number → (participants × combinations) mean rating within that set; NaN if none."""
    result = {}
    for set_number in sorted(int(s) for s in frame["set"].unique()):
        subset = frame[frame["set"] == set_number]
        means, _ = _cell_average(subset, layout.factors, layout.levels, layout.participants)
        result[set_number] = means
    return result


def _cell_average(
    frame: pd.DataFrame,
    factors: tuple[str, ...],
    levels: tuple[tuple[float, ...], ...],
    participants: tuple[str, ...],
) -> tuple[np.ndarray, np.ndarray]:
    p_index = pd.Index(participants).get_indexer(pd.Index(frame["participant"]))
    combo = np.zeros(len(frame), dtype=np.int64)
    for name, values in zip(factors, levels, strict=True):
        code = np.searchsorted(np.asarray(values), frame[name].to_numpy(dtype=np.float64))
        combo = combo * len(values) + code
    n_combos = int(np.prod([len(v) for v in levels]))
    flat = p_index * n_combos + combo
    size = len(participants) * n_combos
    sums = np.bincount(flat, weights=frame["rating"].to_numpy(dtype=np.float64), minlength=size)
    counts = np.bincount(flat, minlength=size)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    shape = (len(participants), n_combos)
    return means.reshape(shape), counts.reshape(shape)
