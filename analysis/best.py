"""Best-parameter selection (paper section 4.3) and its uncertainty.

Each combination's score is the mean over participants of each participant's mean of the sets,
as in the paper (best 2.5, SD 0.33 over the 5 therapists). The SD is the sample SD (ddof = 1)
across participants. A bootstrap over participants (resampling whole raters with replacement,
fixed seed) gives the probability that each combination is the best and a percentile 95 %
confidence interval of the best combination's mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.design import Layout


@dataclass(frozen=True)
class RankedCombination:
    """One combination's score. ``sd`` is NaN with fewer than two participants."""

    combination: int
    params: dict[str, float]
    mean: float
    sd: float
    n_participants: int
    participant_means: dict[str, float]
    participant_tops: int


@dataclass(frozen=True)
class Bootstrap:
    """Uncertainty of the best combination.

    Attributes:
        seed: numpy seed of the resampling, reported so it can be rerun.
        n_resamples: bootstrap replicates.
        p_best: per combination (layout order), the share of replicates where it scored best
            (ties share the replicate).
        best_mean_ci95: percentile 95 % interval of the observed best combination's mean.
    """

    seed: int
    n_resamples: int
    p_best: np.ndarray
    best_mean_ci95: tuple[float, float]


def rank_combinations(layout: Layout) -> list[RankedCombination]:
    """Every combination with data, best first (by mean; ties by smaller SD, then layout order).

    ``participant_tops`` counts the participants for whom the combination is their own highest
    mean; a participant with tied tops counts once for each tied combination.
    """
    cells = layout.cell_means
    observed = ~np.isnan(cells)
    counts = observed.sum(axis=0)
    means = _nanmean(cells)
    sds = np.full(cells.shape[1], np.nan)
    for c in np.flatnonzero(counts > 1):
        sds[c] = float(np.std(cells[observed[:, c], c], ddof=1))
    participant_best = np.nanmax(np.where(observed, cells, -np.inf), axis=1, keepdims=True)
    tops = (observed & (cells == participant_best)).sum(axis=0)
    order = sorted(
        np.flatnonzero(counts > 0).tolist(),
        key=lambda c: (-means[c], np.nan_to_num(sds[c], nan=np.inf), c),
    )
    return [
        RankedCombination(
            combination=c,
            params=layout.params(c),
            mean=float(means[c]),
            sd=float(sds[c]),
            n_participants=int(counts[c]),
            participant_means={
                p: float(cells[i, c]) for i, p in enumerate(layout.participants) if observed[i, c]
            },
            participant_tops=int(tops[c]),
        )
        for c in order
    ]


def bootstrap_best(
    layout: Layout, best_combination: int, seed: int, n_resamples: int = 2000
) -> Bootstrap:
    """Resample participants with replacement; memory stays bounded by working in chunks."""
    rng = np.random.default_rng(seed)
    cells = layout.cell_means
    n_participants, n_combos = cells.shape
    filled = np.nan_to_num(cells, nan=0.0)
    present = (~np.isnan(cells)).astype(np.float64)
    wins = np.zeros(n_combos)
    best_means = np.empty(n_resamples)
    chunk = max(1, 4_000_000 // max(1, n_participants * n_combos))
    done = 0
    while done < n_resamples:
        size = min(chunk, n_resamples - done)
        draws = rng.integers(0, n_participants, size=(size, n_participants))
        weights = np.stack([np.bincount(row, minlength=n_participants) for row in draws])
        weights = weights.astype(np.float64)
        sums = weights @ filled
        ns = weights @ present
        with np.errstate(invalid="ignore", divide="ignore"):
            means = np.where(ns > 0, sums / np.maximum(ns, 1.0), -np.inf)
        top = means.max(axis=1, keepdims=True)
        is_top = means == top
        wins += (is_top / is_top.sum(axis=1, keepdims=True)).sum(axis=0)
        best_means[done:done + size] = means[:, best_combination]
        done += size
    finite = best_means[np.isfinite(best_means)]
    if finite.size:
        low, high = np.percentile(finite, [2.5, 97.5])
        interval = (float(low), float(high))
    else:
        interval = (float("nan"), float("nan"))
    return Bootstrap(seed, n_resamples, wins / n_resamples, interval)


def _nanmean(cells: np.ndarray) -> np.ndarray:
    observed = ~np.isnan(cells)
    counts = observed.sum(axis=0)
    sums = np.where(observed, cells, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        result: np.ndarray = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return result
