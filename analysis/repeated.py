"""Repeated-measures ANOVA with participant as subject (statsmodels ``AnovaRM``).

Every participant rated every combination, so the factors are within-subject and each effect
is tested against its own effect × participant error term: a different, usually more
appropriate, test than the paper's between-cells ANOVA. ``AnovaRM`` needs complete data, so
participants missing any combination are left out of this model only, and named.

``AnovaRM`` builds subject dummy columns, so its cost grows with the square of the number of
participants; above ``ANOVARM_MAX_SUBJECTS`` the same univariate F tests are computed from
orthonormal contrast scores (identical for complete data; the tests check both agree).

Sphericity: for each effect with more than one contrast, Mauchly's W (testable only with more
participants than contrasts) and the Greenhouse–Geisser ε, with the ε-corrected p-value.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from analysis.design import Layout
from analysis.factorial_anova import all_terms, term_name

ANOVARM_MAX_SUBJECTS = 60


@dataclass(frozen=True)
class RmRow:
    term: str
    F: float
    df: float
    df_resid: float
    p: float
    gg_epsilon: float
    p_gg: float
    mauchly_w: float
    mauchly_p: float


@dataclass(frozen=True)
class RepeatedMeasures:
    rows: tuple[RmRow, ...]
    n_subjects: int
    excluded_participants: tuple[str, ...]
    method: str = ""
    skipped_reason: str | None = None


def repeated_measures(layout: Layout) -> RepeatedMeasures:
    complete = ~np.isnan(layout.cell_means).any(axis=1)
    excluded = tuple(p for p, ok in zip(layout.participants, complete, strict=True) if not ok)
    n = int(complete.sum())
    if n < 2:
        return RepeatedMeasures((), n, excluded,
                                "needs at least two participants who rated every combination")
    cells = layout.cell_means[complete]
    subjects = [p for p, ok in zip(layout.participants, complete, strict=True) if ok]
    if n <= ANOVARM_MAX_SUBJECTS:
        tests = anovarm_tests(cells, subjects, layout)
        method = "statsmodels AnovaRM"
    else:
        tests = contrast_tests(cells, layout)
        method = "orthonormal contrasts (equivalent to AnovaRM, faster for many participants)"
    rows = []
    for term in all_terms(len(layout.factors)):
        name = term_name(term, layout.factors)
        f_value, df1, df2, p = tests[name]
        scores = cells @ _effect_contrasts(layout.n_levels, term)
        epsilon, w, w_p = _sphericity(scores)
        p_gg = float(stats.f.sf(f_value, epsilon * df1, epsilon * df2)) \
            if np.isfinite(f_value) and np.isfinite(epsilon) else float("nan")
        rows.append(RmRow(name, f_value, df1, df2, p, epsilon, p_gg, w, w_p))
    return RepeatedMeasures(tuple(rows), n, excluded, method)


Tests = dict[str, tuple[float, float, float, float]]


def anovarm_tests(cells: np.ndarray, subjects: list[str], layout: Layout) -> Tests:
    """Term → (F, df, df_resid, p) from statsmodels ``AnovaRM`` on complete cell means."""
    n = len(subjects)
    codes = layout.combination_codes()
    data: dict[str, object] = {
        "participant": np.repeat(subjects, cells.shape[1]),
        "rating": cells.reshape(-1),
    }
    for column, name in enumerate(layout.factors):
        data[name] = np.tile(np.asarray(layout.levels[column])[codes[:, column]], n).astype(str)
    frame = pd.DataFrame(data)
    from statsmodels.stats.anova import AnovaRM

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = AnovaRM(frame, "rating", "participant", within=list(layout.factors)).fit()
    anova = table.anova_table
    return {
        str(name): (float(row["F Value"]), float(row["Num DF"]), float(row["Den DF"]),
                    float(row["Pr > F"]))
        for name, row in anova.iterrows()
    }


def contrast_tests(cells: np.ndarray, layout: Layout) -> Tests:
    """Term → (F, df, df_resid, p): each effect against its effect × participant error."""
    n = cells.shape[0]
    result: Tests = {}
    for term in all_terms(len(layout.factors)):
        scores = cells @ _effect_contrasts(layout.n_levels, term)
        k = scores.shape[1]
        mean = scores.mean(axis=0)
        ss_effect = n * float(mean @ mean)
        ss_error = float(((scores - mean) ** 2).sum())
        df1, df2 = float(k), float(k * (n - 1))
        if ss_error > 0:
            f_value = (ss_effect / df1) / (ss_error / df2)
            p = float(stats.f.sf(f_value, df1, df2))
        else:
            f_value = p = float("nan")
        result[term_name(term, layout.factors)] = (f_value, df1, df2, p)
    return result


def _orthonormal_contrasts(n_levels: int) -> np.ndarray:
    centred = np.eye(n_levels) - 1.0 / n_levels
    q, _ = np.linalg.qr(centred)
    return q[:, : n_levels - 1]


def _effect_contrasts(n_levels: tuple[int, ...], term: tuple[int, ...]) -> np.ndarray:
    """Orthonormal contrasts (combinations × effect df) of one effect, last factor fastest."""
    matrix = np.ones((1, 1))
    for factor, n in enumerate(n_levels):
        part = _orthonormal_contrasts(n) if factor in term else np.ones((n, 1)) / np.sqrt(n)
        matrix = np.kron(matrix, part)
    return matrix


def _sphericity(scores: np.ndarray) -> tuple[float, float, float]:
    """(Greenhouse–Geisser ε, Mauchly's W, its p) from orthonormal contrast scores."""
    n, k = scores.shape
    if k == 1:
        return 1.0, 1.0, float("nan")  # one contrast: sphericity holds trivially
    cov = np.cov(scores, rowvar=False)
    trace = float(np.trace(cov))
    if trace <= 0:
        return float("nan"), float("nan"), float("nan")
    epsilon = trace**2 / (k * float(np.trace(cov @ cov)))
    if n - 1 < k:
        return epsilon, float("nan"), float("nan")  # W is 0 by rank: not testable
    w = float(np.linalg.det(cov) / (trace / k) ** k)
    factor = (n - 1) - (2 * k**2 + k + 2) / (6 * k)
    chi2 = -factor * np.log(w) if w > 0 else float("inf")
    df = k * (k + 1) / 2 - 1
    return epsilon, w, float(stats.chi2.sf(chi2, df))
