"""Run every analysis on one set of ratings and keep the results together."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from analysis.best import Bootstrap, RankedCombination, bootstrap_best, rank_combinations
from analysis.coding import observation_codes
from analysis.design import Layout, build_layout, check_factors, default_factors, set_cell_means
from analysis.errors import AnalysisInputError
from analysis.factorial_anova import AnovaTable, factorial_anova
from analysis.mixed import MixedModel, mixed_model
from analysis.ordinal import OrdinalModel, ordinal_model
from analysis.ratings import Ratings
from analysis.reliability import Agreement, TestRetest, inter_rater, test_retest
from analysis.repeated import RepeatedMeasures, repeated_measures

DEFAULT_SEED = 20260312
DEFAULT_RESAMPLES = 2000


@dataclass(frozen=True)
class MissingCell:
    participant: str
    params: dict[str, float]
    n_ratings: int
    expected: int


@dataclass(frozen=True)
class Analysis:
    ratings: Ratings
    layout: Layout
    anova: AnovaTable
    ranking: list[RankedCombination]
    bootstrap: Bootstrap
    repeated: RepeatedMeasures
    mixed: MixedModel
    ordinal: OrdinalModel
    retest: list[TestRetest]
    agreement: Agreement
    incomplete_cells: list[MissingCell]
    n_sets: int


def analyze(
    ratings: Ratings,
    factors: Sequence[str] | None = None,
    seed: int = DEFAULT_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> Analysis:
    """The paper's analysis and the extra models.

    Raises:
        AnalysisInputError: bad factors (unknown, constant, non-numeric).
    """
    frame = ratings.frame
    chosen = check_factors(frame, factors) if factors else default_factors(frame)
    if n_resamples < 1:
        raise AnalysisInputError(f"bootstrap resamples must be at least 1, got {n_resamples}")
    layout = build_layout(frame, chosen)
    cells = layout.cell_frame()
    codes = observation_codes([cells[f].to_numpy() for f in chosen], layout.levels)
    anova = factorial_anova(cells["rating"].to_numpy(), codes, layout.n_levels, chosen)
    ranking = rank_combinations(layout)
    boot = bootstrap_best(layout, ranking[0].combination, seed, n_resamples)
    n_sets = int(frame["set"].nunique())
    return Analysis(
        ratings=ratings,
        layout=layout,
        anova=anova,
        ranking=ranking,
        bootstrap=boot,
        repeated=repeated_measures(layout),
        mixed=mixed_model(frame, layout),
        ordinal=ordinal_model(frame, layout),
        retest=test_retest(layout, set_cell_means(frame, layout)),
        agreement=inter_rater(layout),
        incomplete_cells=_incomplete(layout, n_sets),
        n_sets=n_sets,
    )


def _incomplete(layout: Layout, n_sets: int) -> list[MissingCell]:
    """Participant × combination cells with fewer ratings than the number of sets."""
    rows, cols = np.nonzero(layout.cell_sets < n_sets)
    return [
        MissingCell(layout.participants[r], layout.params(c), int(layout.cell_sets[r, c]), n_sets)
        for r, c in zip(rows.tolist(), cols.tolist(), strict=True)
    ]
