"""Sum-to-zero (effect) coded design matrices for factorial models.

With sum coding, the columns of a main effect test that effect averaged over the other
factors (not a simple effect at a reference level), so a joint Wald test of a term's columns
is the usual Type III test. Each term's columns are the Kronecker-style products of its
factors' contrast columns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def sum_contrasts(n_levels: int) -> np.ndarray:
    """Levels × (levels − 1): identity on the first levels, −1 on the last."""
    return np.vstack([np.eye(n_levels - 1), -np.ones((1, n_levels - 1))])


def effect_design(
    codes: np.ndarray, n_levels: Sequence[int], terms: Sequence[Sequence[int]]
) -> tuple[np.ndarray, list[slice]]:
    """Columns for ``terms`` (no intercept) and the column slice of each term."""
    columns: list[np.ndarray] = []
    slices: list[slice] = []
    start = 0
    for term in terms:
        block = np.ones((len(codes), 1))
        for factor in term:
            contrast = sum_contrasts(n_levels[factor])[codes[:, factor]]
            block = (block[:, :, None] * contrast[:, None, :]).reshape(len(codes), -1)
        columns.append(block)
        slices.append(slice(start, start + block.shape[1]))
        start += block.shape[1]
    design = np.column_stack(columns) if columns else np.empty((len(codes), 0))
    return design, slices


def wald_chi2(coef: np.ndarray, cov: np.ndarray) -> float:
    """b' V⁻¹ b for a coefficient group (pseudo-inverse guards near-singular V)."""
    return float(coef @ np.linalg.pinv(cov) @ coef)


def observation_codes(
    values: Sequence[np.ndarray], levels: Sequence[Sequence[float]]
) -> np.ndarray:
    """Level codes (observations × factors) of raw factor values."""
    return np.column_stack([
        np.searchsorted(np.asarray(lv), np.asarray(v, dtype=np.float64))
        for v, lv in zip(values, levels, strict=True)
    ]).astype(np.int64)
