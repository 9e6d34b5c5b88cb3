"""Simulated sessions of an adaptive design, for ``crepitus adaptive simulate`` and the benchmark.

- The simulated rater answers the surface's true mean plus Gaussian noise (SD ``noise_sd``),
  rounded to the scale's step and clipped to the scale.
- The baseline is the paper's procedure with the same rater: a 3 × 3 × 3 grid rated twice
  (54 trials), recommending the cell with the best mean rating (ties: the first in grid order).
  Its levels are the paper's (T_k 0.1/0.15/0.25 N·m, T_smax 0.5/0.65/0.8 N·m, J 0.0025/0.01/
  0.03 kg·m²) where they lie inside the design's box, else the box's ends and middle.
- The simulated two-interval observer answers correctly with ψ(Δ) = 0.5 + 0.5·(1 − λ)·(1 −
  exp(−(Δ/α)^β)) (the chooser's own model, :mod:`.threshold`).

Regret = true best over the design's box − true mean at the recommendation. Every session ``i``
draws from ``numpy.random.default_rng([seed, i])``, so a run is reproducible.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from backend.study.adaptive import optimize, threshold
from backend.study.adaptive.schema import OptimizeSpec, ThresholdSpec
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import Surface

PAPER_GRID_LEVELS = {
    "T_k": (0.1, 0.15, 0.25),
    "T_smax": (0.5, 0.65, 0.8),
    "J": (0.0025, 0.01, 0.03),
}
#: A threshold estimate within this relative error counts as recovered.
THRESHOLD_TOLERANCE = 0.25
#: A recommendation within this many rating points of the best counts as recovered.
REGRET_TOLERANCE = 0.1


@dataclass(frozen=True, slots=True)
class Observer:
    """A simulated two-interval observer: Weibull threshold α, slope β, lapse rate λ."""

    threshold: float
    slope: float
    lapse_rate: float = 0.0

    def p_correct(self, difference: float) -> float:
        core = 1.0 - np.exp(-((difference / self.threshold) ** self.slope))
        return float(0.5 + 0.5 * (1.0 - self.lapse_rate) * core)


def rater(spec: OptimizeSpec, noise_sd: float) -> Callable[[float, np.random.Generator], float]:
    """The simulated rating of a stimulus whose true mean is ``mean``."""
    low, high, step = spec.scale.min, spec.scale.max, spec.scale.step

    def rate(mean: float, rng: np.random.Generator) -> float:
        raw = mean + float(rng.normal(0.0, noise_sd))
        steps = round((raw - low) / step)
        return float(min(max(round(low + steps * step, 10), low), high))

    return rate


def baseline_levels(spec: OptimizeSpec) -> dict[str, tuple[float, ...]]:
    """The baseline grid's levels per searched parameter (see the module docstring)."""
    space = ParameterSpace.of(spec)
    out: dict[str, tuple[float, ...]] = {}
    for i, symbol in enumerate(space.symbols):
        parameter = space.specs[i]
        paper = PAPER_GRID_LEVELS.get(symbol)
        if paper and all(parameter.lower <= v <= parameter.upper for v in paper):
            out[symbol] = paper
            continue
        u = np.zeros(space.dimension)
        levels = []
        for position in (0.0, 0.5, 1.0):
            u[i] = position
            levels.append(space.from_unit(u)[symbol])
        out[symbol] = tuple(levels)
    return out


def _box(spec: OptimizeSpec) -> dict[str, tuple[float, ...]]:
    return {
        s: tuple(p.levels) if p.levels is not None else (p.lower, p.upper)
        for s, p in spec.parameters.items()
    }


def grid_session(
    spec: OptimizeSpec, surface: Surface, noise_sd: float, rng: np.random.Generator
) -> tuple[dict[str, float], float]:
    """One baseline session: (the recommended cell, its true mean)."""
    levels = baseline_levels(spec)
    symbols = list(levels)
    cells = [dict(zip(symbols, c, strict=True)) for c in itertools.product(*levels.values())]
    means = [surface.mean(cell) for cell in cells]
    rate = rater(spec, noise_sd)
    ratings = np.array([[rate(m, rng) for m in means] for _ in range(2)])
    best = int(np.argmax(ratings.mean(axis=0)))
    return cells[best], means[best]


def optimize_session(
    spec: OptimizeSpec, surface: Surface, noise_sd: float, rng: np.random.Generator
) -> tuple[optimize.Recommendation, int]:
    """One simulated optimize session: (the recommendation, the trials it used)."""
    state = optimize.start(spec)
    rate = rater(spec, noise_sd)
    while not optimize.finished(state):
        stimulus = optimize.next_trial(state)
        answer = optimize.Answer(stimulus, rate(surface.mean(stimulus), rng))
        state = optimize.update(state, answer)
    return optimize.recommend(state), len(state.history)


def simulate_optimize(
    spec: OptimizeSpec, surface: Surface, noise_sd: float, sessions: int, seed: int
) -> dict[str, Any]:
    """The ``result.json`` of an optimize design (keys as in issue 14)."""
    best = surface.best(_box(spec))
    per_session: list[dict[str, Any]] = []
    baseline: list[float] = []
    for i in range(sessions):
        rng = np.random.default_rng([seed, i])
        recommendation, trials = optimize_session(spec, surface, noise_sd, rng)
        true = surface.mean(recommendation.stimulus)
        cell, cell_true = grid_session(spec, surface, noise_sd, np.random.default_rng([seed, i, 1]))
        baseline.append(best - cell_true)
        per_session.append({
            "session": i,
            "trials": trials,
            "recommendation": recommendation.stimulus,
            "posterior_mean": recommendation.mean,
            "credible_interval": [recommendation.lower, recommendation.upper],
            "true_mean": true,
            "regret": best - true,
            "baseline_recommendation": cell,
            "baseline_true_mean": cell_true,
        })
    regrets = [s["regret"] for s in per_session]
    return {
        "kind": "optimize",
        "sessions": sessions,
        "trials_per_session": statistics.median(s["trials"] for s in per_session),
        "true_best": best,
        "recovered": sum(r <= REGRET_TOLERANCE + 1e-12 for r in regrets) / sessions,
        "median_regret": statistics.median(regrets),
        "baseline_grid_trials": 2 * int(np.prod([len(v) for v in baseline_levels(spec).values()])),
        "baseline_grid_median_regret": statistics.median(baseline),
        "baseline_grid_recovered": sum(r <= REGRET_TOLERANCE + 1e-12 for r in baseline)
        / sessions,
        "per_session": per_session,
    }


def threshold_session(
    spec: ThresholdSpec, observer: Observer, rng: np.random.Generator
) -> threshold.ThresholdEstimate:
    state = threshold.start(spec)
    while not threshold.finished(state):
        trial = threshold.next_trial(state)
        correct = rng.random() < observer.p_correct(trial.difference)
        chosen = "first" if correct == trial.comparison_first else "second"
        state = threshold.update(state, trial, chosen)
    return threshold.estimate(state)


def simulate_threshold(
    spec: ThresholdSpec, observer: Observer, sessions: int, seed: int
) -> dict[str, Any]:
    """The ``result.json`` of a threshold design (keys as in issue 14)."""
    per_session: list[dict[str, Any]] = []
    for i in range(sessions):
        estimate = threshold_session(spec, observer, np.random.default_rng([seed, i]))
        error = abs(estimate.threshold - observer.threshold) / observer.threshold
        per_session.append({
            "session": i,
            "trials": estimate.trials,
            "threshold": estimate.threshold,
            "threshold_interval": [estimate.threshold_lower, estimate.threshold_upper],
            "slope": estimate.slope,
            "true_threshold": observer.threshold,
            "true_slope": observer.slope,
            "relative_error": error,
        })
    errors = [s["relative_error"] for s in per_session]
    return {
        "kind": "threshold",
        "sessions": sessions,
        "trials_per_session": spec.budget,
        "recovered": sum(e <= THRESHOLD_TOLERANCE for e in errors) / sessions,
        "median_threshold_error": statistics.median(errors),
        "per_session": per_session,
    }
