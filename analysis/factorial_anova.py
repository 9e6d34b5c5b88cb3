"""The paper's ANOVA: a full-factorial between-cells ANOVA on participant × combination means.

With 5 participants and 3 three-level factors this is 135 values, 27 cell parameters and
108 residual degrees of freedom: the paper's F(2, 108). Computed with numpy least squares so it
stays fast for large studies; tests check it against statsmodels ``ols`` + ``anova_lm``.

Sums of squares are Type II: each term is adjusted for every term that does not contain it.
In balanced data Types I, II and III coincide. With unbalanced data (voided trials, a
participant who stopped early) Type II respects marginality, keeps the most power for main
effects when interactions are small (Langsrud 2003), and stays defined when some combination
has no data at all, where Type III's contrasts are not estimable. Degrees of freedom come from
matrix ranks, so empty cells reduce them instead of failing.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class AnovaRow:
    """One effect. ``F`` and ``p`` are NaN when there are no residual degrees of freedom."""

    term: str
    sum_sq: float
    df: int
    mean_sq: float
    F: float
    p: float
    partial_eta_sq: float


@dataclass(frozen=True)
class AnovaTable:
    rows: tuple[AnovaRow, ...]
    residual_sum_sq: float
    df_resid: int
    n_obs: int
    ss_type: str

    def row(self, term: str) -> AnovaRow:
        for row in self.rows:
            if row.term == term:
                return row
        raise KeyError(term)


def all_terms(n_factors: int) -> list[tuple[int, ...]]:
    """Main effects, then two-way, ... up to the full interaction (statsmodels order)."""
    return [
        combo
        for size in range(1, n_factors + 1)
        for combo in itertools.combinations(range(n_factors), size)
    ]


def term_name(term: Sequence[int], factors: Sequence[str]) -> str:
    return ":".join(factors[i] for i in term)


def _indicator_block(codes: np.ndarray, n_levels: Sequence[int], term: Sequence[int]) -> np.ndarray:
    """One-hot columns of the joint levels of the factors in ``term`` (unused ones dropped)."""
    joint = np.zeros(len(codes), dtype=np.int64)
    for i in term:
        joint = joint * n_levels[i] + codes[:, i]
    used, inverse = np.unique(joint, return_inverse=True)
    block = np.zeros((len(codes), len(used)))
    block[np.arange(len(codes)), inverse] = 1.0
    return block


def _fit(y: np.ndarray, blocks: Sequence[np.ndarray]) -> tuple[float, int]:
    """Residual sum of squares and rank of the model spanned by an intercept and ``blocks``."""
    design = np.column_stack([np.ones(len(y)), *blocks])
    coef, _, rank, _ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coef
    return float(residual @ residual), int(rank)


def factorial_anova(
    y: np.ndarray, codes: np.ndarray, n_levels: Sequence[int], factors: Sequence[str]
) -> AnovaTable:
    """Type II full-factorial ANOVA.

    Args:
        y: response, one value per observation (a participant × combination mean rating).
        codes: integer level codes (observations × factors).
        n_levels: levels per factor.
        factors: factor names, used to name the terms (joined with ':').
    """
    y = np.asarray(y, dtype=np.float64)
    terms = all_terms(len(factors))
    blocks = {term: _indicator_block(codes, n_levels, term) for term in terms}
    rss_full, rank_full = _fit(y, list(blocks.values()))
    df_resid = len(y) - rank_full
    rows = []
    balanced = _is_balanced(codes, n_levels)
    for term in terms:
        others = [t for t in terms if not set(term) <= set(t)]
        rss_without, rank_without = _fit(y, [blocks[t] for t in others])
        rss_with, rank_with = _fit(y, [blocks[t] for t in [*others, term]])
        sum_sq = max(rss_without - rss_with, 0.0)
        df = rank_with - rank_without
        mean_sq = sum_sq / df if df > 0 else float("nan")
        if df_resid > 0 and df > 0:
            mse = rss_full / df_resid
            f_value = mean_sq / mse if mse > 0 else float("inf")
            p_value = float(stats.f.sf(f_value, df, df_resid))
        else:
            f_value = p_value = float("nan")
        denominator = sum_sq + rss_full
        eta = sum_sq / denominator if denominator > 0 else float("nan")
        rows.append(AnovaRow(term_name(term, factors), sum_sq, df, mean_sq, f_value, p_value, eta))
    ss_type = "balanced (Types I, II, III coincide)" if balanced else "Type II"
    return AnovaTable(tuple(rows), rss_full, df_resid, len(y), ss_type)


def _is_balanced(codes: np.ndarray, n_levels: Sequence[int]) -> bool:
    joint = np.zeros(len(codes), dtype=np.int64)
    for i, n in enumerate(n_levels):
        joint = joint * n + codes[:, i]
    counts = np.bincount(joint, minlength=int(np.prod(n_levels)))
    return bool(counts.min() == counts.max())
