"""Reliability of the ratings: test–retest (set 1 vs set 2) and agreement between therapists.

Intraclass correlations follow Shrout & Fleiss (1979) from a two-way ANOVA on a complete
targets × raters table: ICC(2,1) is the absolute agreement of single ratings with raters as a
random sample, ICC(2,k) the reliability of the mean of k raters, ICC(3,1) the consistency.
Kendall's W (with the tie correction) measures how similarly raters rank the combinations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from analysis.design import Layout


@dataclass(frozen=True)
class Icc:
    icc2_1: float
    icc2_k: float
    icc3_1: float
    n_targets: int
    n_raters: int


@dataclass(frozen=True)
class TestRetest:
    """Set 1 against set 2 for one participant, over the combinations rated in both."""

    participant: str
    n_combinations: int
    icc2_1: float
    pearson_r: float


@dataclass(frozen=True)
class Agreement:
    """Agreement across participants over the combinations every participant rated."""

    icc: Icc | None
    kendall_w: float
    chi2: float
    df: int
    p: float
    n_combinations: int
    n_raters: int


def intraclass(table: np.ndarray) -> Icc:
    """ICCs of a complete table (targets × raters). NaN when undefined (no variance)."""
    n, k = table.shape
    grand = table.mean()
    ss_rows = k * float(((table.mean(axis=1) - grand) ** 2).sum())
    ss_cols = n * float(((table.mean(axis=0) - grand) ** 2).sum())
    ss_total = float(((table - grand) ** 2).sum())
    ss_error = ss_total - ss_rows - ss_cols
    if n < 2 or k < 2:
        nan = float("nan")
        return Icc(nan, nan, nan, n, k)
    msr = ss_rows / (n - 1)
    msc = ss_cols / (k - 1)
    mse = ss_error / ((n - 1) * (k - 1))
    icc2_1 = _ratio(msr - mse, msr + (k - 1) * mse + k * (msc - mse) / n)
    icc2_k = _ratio(msr - mse, msr + (msc - mse) / n)
    icc3_1 = _ratio(msr - mse, msr + (k - 1) * mse)
    return Icc(icc2_1, icc2_k, icc3_1, n, k)


def kendall_w(table: np.ndarray) -> tuple[float, float, int, float]:
    """Kendall's W of a complete table (targets × raters): (W, chi², df, p)."""
    n, m = table.shape
    if n < 2 or m < 2:
        return float("nan"), float("nan"), max(n - 1, 0), float("nan")
    ranks = np.column_stack([stats.rankdata(table[:, j]) for j in range(m)])
    rank_sums = ranks.sum(axis=1)
    s = float(((rank_sums - rank_sums.mean()) ** 2).sum())
    ties = 0.0
    for j in range(m):
        _, counts = np.unique(table[:, j], return_counts=True)
        ties += float((counts**3 - counts).sum())
    denominator = m**2 * (n**3 - n) - m * ties
    w = 12.0 * s / denominator if denominator > 0 else float("nan")
    chi2 = m * (n - 1) * w
    p = float(stats.chi2.sf(chi2, n - 1)) if np.isfinite(chi2) else float("nan")
    return w, chi2, n - 1, p


def test_retest(layout: Layout, set_means: dict[int, np.ndarray]) -> list[TestRetest]:
    """Per participant: set 1 vs set 2 ratings over combinations rated in both.

    Args:
        layout: the study layout (participants and combinations).
        set_means: set number → array (participants × combinations) of that set's rating.
    """
    if 1 not in set_means or 2 not in set_means:
        return []
    first, second = set_means[1], set_means[2]
    results = []
    for i, participant in enumerate(layout.participants):
        both = ~np.isnan(first[i]) & ~np.isnan(second[i])
        a, b = first[i, both], second[i, both]
        icc = intraclass(np.column_stack([a, b])).icc2_1 if both.sum() >= 2 else float("nan")
        r = _pearson(a, b)
        results.append(TestRetest(participant, int(both.sum()), icc, r))
    return results


def inter_rater(layout: Layout) -> Agreement:
    """Agreement of the participants' mean ratings (over sets) across combinations."""
    complete = ~np.isnan(layout.cell_means).any(axis=0)
    table = layout.cell_means[:, complete].T
    n, m = table.shape
    if m < 2 or n < 2:
        return Agreement(None, float("nan"), float("nan"), max(n - 1, 0), float("nan"), n, m)
    w, chi2, df, p = kendall_w(table)
    return Agreement(intraclass(table), w, chi2, df, p, n, m)


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def _ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator != 0 else float("nan")
