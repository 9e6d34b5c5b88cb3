"""Benchmark of the adaptive designs (issue 14). Prints one JSON object; not a timed test.

* ``optimize``: per surface, the median regret of ``experiments/adaptive_best.toml``
  with 20 and with 54 trials, against the paper's 27 × 2 grid (54 trials, best cell mean) with
  the same simulated rater (noise SD 0.3, rounded to 0.05, clipped to 1–3), measured in the same
  run. Surfaces: the two shipped ones and ``--random`` random smooth surfaces drawn here (bumps,
  quadratic bowls, sums of random cosines; optima inside and on the box), and ``--family-surfaces``
  of each seeded family in ``--family`` (``family_surface``; family 1 is the one choices were
  compared on; families 2–7, the default, are held out). Surfaces run in ``--jobs``
  processes. Each session runs once to 54 trials; its 20-trial regret is the recommendation of
  a copy that branched off at trial 20's ``branch_point`` (20 − ``final_trials`` −
  ``replicate_trials``) and ran a 20-trial budget's last trials (``sessions_at``: the same as a
  20-trial session).
  Targets: 20-trial median regret ≤ the grid's, 54-trial ≤ half of it.
* ``threshold``: recovery (estimate within 25 %) of ``threshold_t_smax.toml`` in 40 trials,
  observer α = 0.05 N·m, β = 3.5; target ≥ 80 %.
* ``chooser_ms``: median wall time of ``next_trial(state)`` at trial 20 and trial 60; and,
  through the lab's store path (``store_trial_20`` / ``store_trial_60``), the median wall time
  of ``SessionService.submit_rating`` for the 20th / 60th answer of an adaptive session on a real
  SQLite file: the rating's commit (with the chooser state), then the chooser, then the next
  trial appended in its own transaction. That is an upper bound of "an answer's commit → the
  next trial ready" (it also holds the rating's own commit). Target ≤ 200 ms.

Run: ``.venv/bin/python benchmarks/adaptive.py [--sessions 200] [--random 6]
[--random-sessions 60] [--family 2,3] [--family-surfaces 24] [--family-sessions 60] [--jobs 2]``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import itertools
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from backend.study.adaptive import optimize, threshold
from backend.study.adaptive.schema import DeviceLimits, OptimizeSpec, ThresholdSpec, load_adaptive
from backend.study.adaptive.simulate import (
    REGRET_TOLERANCE,
    Observer,
    _box,
    baseline_levels,
    grid_session,
    rater,
    simulate_threshold,
)
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import Surface, load_surface

ROOT = Path(__file__).resolve().parents[1]
LIMITS = DeviceLimits(torque_limit=2.8, period=0.001, damping=0.3)
NOISE_SD = 0.3


def random_surface(seed: int, space: ParameterSpace) -> Callable[[np.ndarray], float]:
    """A random smooth rating surface over the normalized box (ratings 1–3)."""
    rng = np.random.default_rng([20261213, seed])
    kind = seed % 3
    d = space.dimension
    if kind == 0:  # a bump, optimum anywhere in the box's inner 70 %
        centre = rng.uniform(0.15, 0.85, d)
        width = rng.uniform(0.3, 0.5, d)
        base, amplitude = rng.uniform(1.1, 1.5), rng.uniform(1.0, 1.4)
        return lambda u: float(
            base + amplitude * np.exp(-0.5 * np.sum(((u - centre) / width) ** 2))
        )
    if kind == 1:  # a quadratic bowl, optimum possibly on the boundary
        centre = rng.uniform(-0.1, 1.1, d)
        curvature = rng.uniform(1.0, 3.0, d)
        top = rng.uniform(2.4, 2.8)
        return lambda u: float(np.clip(top - np.sum(curvature * (u - centre) ** 2), 1.0, 3.0))
    frequencies = rng.normal(0.0, 1.0 / 0.6, (30, d))
    phases = rng.uniform(0, 2 * np.pi, 30)
    weights = rng.normal(0.0, 1.0, 30)
    probe = np.random.default_rng(0).uniform(0, 1, (4000, d))
    values = np.cos(probe @ frequencies.T + phases) @ weights
    low, high = float(values.min()), float(values.max())
    return lambda u: float(
        1.2 + 1.5 * ((np.cos(u @ frequencies.T + phases) @ weights) - low) / (high - low)
    )


FAMILY_TUNING = 1
#: Held out: family 2 was generated and run once after the first chooser was fixed, and then
#: seen (it was the record the additive kernel was chosen against, on family 1); family 3 was
#: added, unseen, once the additive kernel was fixed, and seen in that record; families 4 (the
#: same generator) and 5 (``shaped_surface``: other shapes) were added, unseen, before the
#: recommendation rule of session 6 was studied (docs/adaptive.md, "Benchmark"); family 6
#: (``mixed_surface``: mixtures of shapes) was added, unseen, and run once with the shipped
#: chooser before anything of session 7 was tried; family 7 (``held_out_surface``: plateaus
#: with a narrow top, skewed peaks, optima near but off a paper cell, multiplicative
#: interactions) was added, unseen, and run once with the shipped chooser before anything of
#: session 8 was tried, and is not tuned on (session 8 tuned on families 1, 5 and 6).
FAMILY_HELD_OUT = (2, 3, 4, 5, 6, 7)
#: Family 7's shapes, by ``index % 4``.
SHAPES_7 = ("plateau_top", "skewed", "off_cell", "product")
#: Family 5's shapes, by ``index % 4``.
SHAPES = ("ridge", "plateau", "near_cell", "two_peaks")
#: Where a family surface's optimum lies, in turn: inside the box, on a face, on an edge, at a
#: corner (the paper's best cell lay on the grid's edge).
PLACES = ("interior", "face", "edge", "corner")


def family_surface(
    family: int, index: int, dimension: int, cells: np.ndarray | None = None
) -> Callable[[np.ndarray], float]:
    """Surface ``index`` of the seeded family ``family``: a smooth rating surface over the
    normalized box (ratings 1–3), drawn from ``default_rng([20261213, family, index])``.
    Family 5 is :func:`shaped_surface` (it needs ``cells``, the paper grid's cells in
    normalized coordinates, ``paper_cells``), family 6 :func:`mixed_surface`, family 7
    :func:`held_out_surface` (it needs ``cells`` too); every other
    family is drawn as follows.

    Its optimum is aimed ``PLACES[index % 4]``: for a face, edge or corner, the peak's centre
    lies up to 0.25 outside the box on 1, 2 or 3 axes, so the box's best is on its boundary
    with a slope there (the rotation and the ripple may move it along the boundary). The
    shape is, by ``(index // 4) % 3``: an anisotropic rotated Gaussian bump (widths 0.3–0.8
    of the box), an additive sum of 1-D peaks (the paper's main-effects form; widths 0.5–1.0)
    or a quadratic bowl; each gets a small
    random cosine ripple (amplitude ≤ 8 % of the range) so it is not symmetric. It is rescaled
    so that its best over the box is 2.4–2.9 and its range 0.7–1.4 rating points (the paper
    surface: best 2.94, range 1.5; its 27 cells span 1.0). Nothing here reads the chooser.
    """
    if family == 5:
        if cells is None:
            raise ValueError("family 5 needs the paper grid's cells (paper_cells)")
        return shaped_surface(index, dimension, cells)
    if family == 6:
        return mixed_surface(index, dimension)
    if family == 7:
        if cells is None:
            raise ValueError("family 7 needs the paper grid's cells (paper_cells)")
        return held_out_surface(index, dimension, cells)
    rng = np.random.default_rng([20261213, family, index])
    d = dimension
    place = PLACES[index % 4]
    on_bound = {"interior": 0, "face": 1, "edge": 2, "corner": 3}[place]
    centre = rng.uniform(0.15, 0.85, d)
    for axis in rng.permutation(d)[: min(on_bound, d)]:
        outside = rng.uniform(0.0, 0.25)
        centre[axis] = -outside if rng.random() < 0.5 else 1.0 + outside
    shape = (index // 4) % 3
    width = rng.uniform(0.3, 0.8, d)
    rotation, _ = np.linalg.qr(rng.normal(size=(d, d)))

    def core(u: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(u) - centre
        if shape == 0:
            z = (x @ rotation) / width
            return np.asarray(np.exp(-0.5 * np.sum(z**2, axis=1)), dtype=np.float64)
        if shape == 1:
            peaks = np.sum(np.exp(-0.5 * (x / (width + 0.2)) ** 2), axis=1) / d
            return np.asarray(peaks, dtype=np.float64)
        return np.asarray(-np.sum(((x @ rotation) / width) ** 2, axis=1), dtype=np.float64)

    return _rescaled(rng, d, core)


def _rescaled(
    rng: np.random.Generator,
    d: int,
    core: Callable[[np.ndarray], np.ndarray],
    top_range: tuple[float, float] = (2.4, 2.9),
    spread_range: tuple[float, float] = (0.7, 1.4),
) -> Callable[[np.ndarray], float]:
    """``core`` (vectorised over rows of u) plus a small random cosine ripple (≤ 8 % of its
    range), rescaled so that its best over the box is uniform in ``top_range`` (2.4–2.9) and
    its range uniform in ``spread_range`` (0.7–1.4), clipped to 1–3 (as ``family_surface``)."""
    ripple_k = rng.normal(0.0, 1.0 / 0.35, (4, d))
    ripple_phase = rng.uniform(0.0, 2 * np.pi, 4)
    ripple_w = rng.normal(0.0, 1.0, 4)

    def ripple(u: np.ndarray) -> np.ndarray:
        return np.asarray(np.cos(np.atleast_2d(u) @ ripple_k.T + ripple_phase) @ ripple_w)

    corners = np.array(list(itertools.product((0.0, 1.0), repeat=d)))
    probe = np.vstack([np.random.default_rng(0).uniform(0.0, 1.0, (20000, d)), corners])
    c, r = core(probe), ripple(probe)
    span = float(c.max() - c.min())
    scale = rng.uniform(0.0, 0.08) * span / max(float(np.abs(r).max()), 1e-12)
    values = c + scale * r
    low, high = float(values.min()), float(values.max())
    top = rng.uniform(*top_range)
    spread = rng.uniform(*spread_range)

    def mean(u: np.ndarray) -> float:
        v = float((core(np.atleast_2d(u)) + scale * ripple(u))[0])
        return float(np.clip((v - high) / (high - low) * spread + top, 1.0, 3.0))

    return mean


def paper_cells(spec: OptimizeSpec) -> np.ndarray:
    """The paper grid's 27 cells (``baseline_levels``) in the box's normalized coordinates."""
    space = ParameterSpace.of(spec)
    levels = baseline_levels(spec)
    return np.array(
        [
            space.to_unit(dict(zip(levels, cell, strict=True)))
            for cell in itertools.product(*levels.values())
        ]
    )


def shaped_surface(index: int, dimension: int, cells: np.ndarray) -> Callable[[np.ndarray], float]:
    """Family 5, surface ``index``: shapes families 1–4 do not have, drawn from
    ``default_rng([20261213, 5, index])``, by ``SHAPES[index % 4]``:

    * ``ridge``: a long ridge, narrow (width 0.08–0.2) across one random direction and rising
      gently (a linear slope) along another, its crest through a random point of the box;
    * ``plateau``: a flat top (a logistic of an anisotropic distance, radius 0.2–0.45,
      edge 0.03–0.08) with a slight random tilt across it, centred anywhere in [−0.1, 1.1]^d;
    * ``near_cell``: a broad anisotropic bump (widths 0.4–0.9) centred within about 0.05 of a
      random cell of the paper grid (``cells``): the class on which the grid is very good;
    * ``two_peaks``: two Gaussian bumps (widths 0.15–0.4) centred in [−0.1, 1.1]^d, the second
      0.7–0.95 of the first's height.

    Each then has the ripple and rescaling of ``family_surface`` (best 2.4–2.9, range 0.7–1.4).
    Defined before any chooser was run on it; nothing here reads the chooser.
    """
    rng = np.random.default_rng([20261213, 5, index])
    d = dimension
    shape = SHAPES[index % 4]
    rotation, _ = np.linalg.qr(rng.normal(size=(d, d)))
    if shape == "ridge":
        through = rng.uniform(0.1, 0.9, d)
        width = rng.uniform(0.08, 0.2)
        slope = rng.uniform(0.1, 0.4)

        def core(u: np.ndarray) -> np.ndarray:
            z = (u - through) @ rotation
            return np.asarray(np.exp(-0.5 * (z[:, 0] / width) ** 2) + slope * z[:, 1])

    elif shape == "plateau":
        centre = rng.uniform(-0.1, 1.1, d)
        axes = rng.uniform(0.6, 1.4, d)
        radius = rng.uniform(0.2, 0.45)
        edge = rng.uniform(0.03, 0.08)
        tilt = rng.normal(0.0, 0.05, d)

        def core(u: np.ndarray) -> np.ndarray:
            r = np.sqrt(np.sum((((u - centre) @ rotation) / axes) ** 2, axis=1))
            return np.asarray(1.0 / (1.0 + np.exp((r - radius) / edge)) + (u - centre) @ tilt)

    elif shape == "near_cell":
        centre = cells[rng.integers(len(cells))] + rng.normal(0.0, 0.03, d)
        width = rng.uniform(0.4, 0.9, d)

        def core(u: np.ndarray) -> np.ndarray:
            z = ((u - centre) @ rotation) / width
            return np.asarray(np.exp(-0.5 * np.sum(z**2, axis=1)))

    else:
        centres = rng.uniform(-0.1, 1.1, (2, d))
        widths = rng.uniform(0.15, 0.4, (2, d))
        second = rng.uniform(0.7, 0.95)

        def core(u: np.ndarray) -> np.ndarray:
            a = np.exp(-0.5 * np.sum(((u - centres[0]) / widths[0]) ** 2, axis=1))
            b = np.exp(-0.5 * np.sum(((u - centres[1]) / widths[1]) ** 2, axis=1))
            return np.asarray(a + second * b)

    return _rescaled(rng, d, core)


def mixed_surface(index: int, dimension: int) -> Callable[[np.ndarray], float]:
    """Family 6, surface ``index``: mixtures of the other families' shapes, drawn from
    ``default_rng([20261213, 6, index])`` (held out: defined and run once with the shipped
    chooser before session 7 tried anything; never tuned on).

    The main peak is a rotated anisotropic Gaussian, sharper than families 1–4 (widths
    0.12–0.5), its centre aimed ``PLACES[index % 4]`` as in ``family_surface`` (up to 0.3
    outside the box on 1, 2 or 3 axes). To it are added, each with probability 1/2: a second
    peak (0.5–0.9 of the first's height, widths 0.15–0.5, centred anywhere in [−0.1, 1.1]^d);
    a rotated ridge (width 0.08–0.25 across a random direction, height 0.3–0.8 of the peak's);
    a linear tilt (up to 0.3 across the box). Then the ripple of ``family_surface``, and a
    rescaling to a best of 2.3–2.95 and a range of 0.5–1.5 rating points (wider than the
    other families' 0.7–1.4, both ways). Nothing here reads the chooser.
    """
    rng = np.random.default_rng([20261213, 6, index])
    d = dimension
    on_bound = {"interior": 0, "face": 1, "edge": 2, "corner": 3}[PLACES[index % 4]]
    centre = rng.uniform(0.1, 0.9, d)
    for axis in rng.permutation(d)[: min(on_bound, d)]:
        outside = rng.uniform(0.0, 0.3)
        centre[axis] = -outside if rng.random() < 0.5 else 1.0 + outside
    width = rng.uniform(0.12, 0.5, d)
    rotation, _ = np.linalg.qr(rng.normal(size=(d, d)))
    second = rng.random() < 0.5
    centre_2 = rng.uniform(-0.1, 1.1, d)
    width_2 = rng.uniform(0.15, 0.5, d)
    height_2 = rng.uniform(0.5, 0.9)
    ridge = rng.random() < 0.5
    ridge_through = rng.uniform(0.1, 0.9, d)
    ridge_direction = rng.normal(size=d)
    ridge_direction /= np.linalg.norm(ridge_direction)
    ridge_width = rng.uniform(0.08, 0.25)
    ridge_height = rng.uniform(0.3, 0.8)
    tilted = rng.random() < 0.5
    tilt = rng.normal(0.0, 1.0, d)
    tilt *= rng.uniform(0.0, 0.3) / max(float(np.sum(np.abs(tilt))), 1e-12)

    def core(u: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(u)
        z = ((x - centre) @ rotation) / width
        total = np.exp(-0.5 * np.sum(z**2, axis=1))
        if second:
            total = total + height_2 * np.exp(
                -0.5 * np.sum(((x - centre_2) / width_2) ** 2, axis=1)
            )
        if ridge:
            across = (x - ridge_through) @ ridge_direction
            total = total + ridge_height * np.exp(-0.5 * (across / ridge_width) ** 2)
        if tilted:
            total = total + (x - 0.5) @ tilt
        return np.asarray(total, dtype=np.float64)

    return _rescaled(rng, d, core, top_range=(2.3, 2.95), spread_range=(0.5, 1.5))


def held_out_surface(
    index: int, dimension: int, cells: np.ndarray
) -> Callable[[np.ndarray], float]:
    """Family 7, surface ``index``: shapes of another character than families 1–6, drawn from
    ``default_rng([20261213, 7, index])`` by ``SHAPES_7[index % 4]`` (held out: defined and run
    once with the shipped chooser before session 8 tried anything; never tuned on):

    * ``plateau_top``: a broad flat plateau (a logistic of an anisotropic distance, radius
      0.3–0.5, edge 0.04–0.1, centred in [0.1, 0.9]^d) at 0.6–0.85 of the height, with a
      narrow peak (widths 0.07–0.15) somewhere on it: the best region is small, the near-best
      one large;
    * ``skewed``: an asymmetric (split-normal) rotated peak, on each axis steep on one side
      (width 0.08–0.2) and shallow on the other (0.4–0.9), centred in [−0.15, 1.15]^d;
    * ``off_cell``: a bump (widths 0.25–0.5, rotated) centred 0.1–0.2 (normalized distance)
      from a random cell of the paper grid (``cells``), in a random direction: near a cell
      but not on it;
    * ``product``: a product of 1-D bumps, ∏_i (b_i + (1 − b_i)·exp(−½((u_i − c_i)/w_i)²)),
      floors b_i 0–0.5, widths 0.2–0.6, centres in [−0.1, 1.1]: multiplicative interactions
      (a high rating only where every factor is right), which the additive prior lacks.

    Each then has the ripple and rescaling of ``family_surface`` (best 2.4–2.9, range
    0.7–1.4). Nothing here reads the chooser.
    """
    rng = np.random.default_rng([20261213, 7, index])
    d = dimension
    shape = SHAPES_7[index % 4]
    rotation, _ = np.linalg.qr(rng.normal(size=(d, d)))
    if shape == "plateau_top":
        centre = rng.uniform(0.1, 0.9, d)
        axes = rng.uniform(0.7, 1.3, d)
        radius, edge = rng.uniform(0.3, 0.5), rng.uniform(0.04, 0.1)
        level = rng.uniform(0.6, 0.85)
        peak = np.clip(centre + rng.uniform(-0.25, 0.25, d), 0.0, 1.0)
        peak_width = rng.uniform(0.07, 0.15, d)

        def core(u: np.ndarray) -> np.ndarray:
            r = np.sqrt(np.sum((((u - centre) @ rotation) / axes) ** 2, axis=1))
            spike = np.exp(-0.5 * np.sum(((u - peak) / peak_width) ** 2, axis=1))
            return np.asarray(level / (1.0 + np.exp((r - radius) / edge)) + (1 - level) * spike)

    elif shape == "skewed":
        centre = rng.uniform(-0.15, 1.15, d)
        steep, shallow = rng.uniform(0.08, 0.2, d), rng.uniform(0.4, 0.9, d)
        steep_above = rng.random(d) < 0.5

        def core(u: np.ndarray) -> np.ndarray:
            z = (u - centre) @ rotation
            above = z > 0
            width = np.where(above == steep_above, steep, shallow)
            return np.asarray(np.exp(-0.5 * np.sum((z / width) ** 2, axis=1)))

    elif shape == "off_cell":
        direction = rng.normal(size=d)
        direction /= np.linalg.norm(direction)
        centre = cells[rng.integers(len(cells))] + rng.uniform(0.1, 0.2) * direction
        width = rng.uniform(0.25, 0.5, d)

        def core(u: np.ndarray) -> np.ndarray:
            z = ((u - centre) @ rotation) / width
            return np.asarray(np.exp(-0.5 * np.sum(z**2, axis=1)))

    else:
        centre = rng.uniform(-0.1, 1.1, d)
        floor = rng.uniform(0.0, 0.5, d)
        width = rng.uniform(0.2, 0.6, d)

        def core(u: np.ndarray) -> np.ndarray:
            factors = floor + (1.0 - floor) * np.exp(-0.5 * ((u - centre) / width) ** 2)
            return np.asarray(np.prod(factors, axis=1))

    return _rescaled(rng, d, core)


def write_surface(path: Path, space: ParameterSpace, mean: Callable[[np.ndarray], float]) -> None:
    """The surface on a 9-point-per-axis grid of the box, as SURFACE.csv."""
    axis = np.linspace(0.0, 1.0, 9)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*space.symbols, "mean"])
        for point in itertools.product(axis, repeat=space.dimension):
            u = np.array(point)
            stimulus = space.from_unit(u)
            writer.writerow([*stimulus.values(), f"{mean(space.to_unit(stimulus)):.4f}"])


def branch_point(spec: OptimizeSpec, budget: int) -> int:
    """The trial from which a session of ``budget`` trials depends on its budget: its last
    ``final_trials`` and ``replicate_trials`` (before them the chooser reads no budget)."""
    options = spec.optimize
    return max(0, budget - options.final_trials - options.replicate_trials)


def run_trials(
    spec: OptimizeSpec,
    surface: Surface,
    state: optimize.OptimizeState,
    rng: np.random.Generator,
    until: int,
) -> optimize.OptimizeState:
    """``state`` continued with ``spec``'s chooser to ``until`` answers, the simulated rater
    (noise SD ``NOISE_SD``) drawing from ``rng`` (one normal per trial)."""
    rate = rater(spec, NOISE_SD)
    state = optimize.OptimizeState(spec, state.history)
    while len(state.history) < until:
        stimulus = optimize.next_trial(state)
        state = optimize.update(
            state, optimize.Answer(stimulus, rate(surface.mean(stimulus), rng))
        )
    return state


def sessions_at(
    spec: OptimizeSpec,
    surface: Surface,
    budgets: list[int],
    sessions: int,
    histories: list[list[dict[str, object]]] | None = None,
    first: int = 0,
) -> dict[int, list[float]]:
    """Per budget, every session's regret (true best − true mean at the recommendation).
    ``histories``, if given, receives each session's answers at the largest budget
    (``OptimizeState.to_dict``'s ``history``), so other recommendation rules can be replayed
    on the same sessions.

    A session's trials before its ``branch_point`` do not depend on its budget (with
    ``stop_probability = 1``, the shipped design), so each session runs once to the largest
    branch point, and from each budget's branch point a copy (its state and its rater's random
    generator) runs that budget's last trials: the same as a run with budget n (same rater,
    same seeds as ``simulate_optimize``: ``default_rng([1, i])`` for session i), at a fraction
    of the cost. ``first``: the first session's index (sessions ``first`` … ``first +
    sessions − 1``).
    """
    assert spec.optimize.stop_probability >= 1.0
    best = surface.best(_box(spec))
    out: dict[int, list[float]] = {b: [] for b in budgets}
    specs = {b: OptimizeSpec.model_validate({**spec.model_dump(), "budget": b}) for b in budgets}
    branches = sorted((branch_point(specs[b], b), b) for b in budgets)
    common = specs[max(budgets)]
    for i in range(first, first + sessions):
        rng = np.random.default_rng([1, i])
        state = optimize.start(common)
        last: optimize.OptimizeState | None = None
        for point, b in branches:
            state = run_trials(common, surface, state, rng, point)
            final = run_trials(specs[b], surface, state, copy.deepcopy(rng), b)
            out[b].append(best - surface.mean(optimize.recommend(final).stimulus))
            if b == max(budgets):
                last = final
        if histories is not None and last is not None:
            histories.append(last.to_dict()["history"])
    return out


def grid_regrets(
    spec: OptimizeSpec, surface: Surface, sessions: int, first: int = 0
) -> list[float]:
    """The paper's 27 × 2 grid with the same rater, session i seeded ``[1, i, 1]`` (as in
    ``simulate_optimize``): each session's regret, sessions ``first`` … ``first + sessions − 1``."""
    best = surface.best(_box(spec))
    return [
        best - grid_session(spec, surface, NOISE_SD, np.random.default_rng([1, i, 1]))[1]
        for i in range(first, first + sessions)
    ]


def optimize_targets(spec: OptimizeSpec, surface: Surface, sessions: int) -> dict[str, object]:
    regrets = sessions_at(spec, surface, [20, 54], sessions)
    grid = grid_regrets(spec, surface, sessions)
    out: dict[str, object] = {}
    for trials in (20, 54):
        out[f"median_regret_{trials}"] = round(statistics.median(regrets[trials]), 4)
        out[f"recovered_{trials}"] = round(
            sum(r <= REGRET_TOLERANCE + 1e-12 for r in regrets[trials]) / sessions, 4
        )
    baseline = statistics.median(grid)
    out["baseline_grid_median_regret"] = round(baseline, 4)
    out["baseline_grid_recovered"] = round(
        sum(r <= REGRET_TOLERANCE + 1e-12 for r in grid) / sessions, 4
    )
    out["target_20_met"] = float(out["median_regret_20"]) <= round(baseline, 4)  # type: ignore[arg-type]
    out["target_54_met"] = float(out["median_regret_54"]) <= round(baseline, 4) / 2  # type: ignore[arg-type]
    return out


def _surface_targets(job: tuple[str, str, int]) -> dict[str, object]:
    """``optimize_targets`` of one (name, SURFACE.csv, sessions), in a worker process."""
    name, path, sessions = job
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(best, OptimizeSpec)
    surface = load_surface(Path(path), tuple(best.parameters))
    out = optimize_targets(best, surface, sessions)
    print(name, out, file=sys.stderr, flush=True)
    return out


def chooser_ms(spec: OptimizeSpec, surface: Surface, trials: int, repeats: int) -> float:
    rate = rater(spec, NOISE_SD)
    long = OptimizeSpec.model_validate({**spec.model_dump(), "budget": trials + 1})
    samples = []
    for r in range(repeats):
        rng = np.random.default_rng([7, r])
        state = optimize.start(long)
        for _ in range(trials):
            stimulus = optimize.next_trial(state)
            answer = optimize.Answer(stimulus, rate(surface.mean(stimulus), rng))
            state = optimize.update(state, answer)
        t0 = time.perf_counter()
        optimize.next_trial(state)
        samples.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(samples)


def threshold_chooser_ms(spec: ThresholdSpec, trials: int, repeats: int) -> float:
    observer = Observer(0.05, 3.5)
    samples = []
    for r in range(repeats):
        rng = np.random.default_rng([8, r])
        state = threshold.start(spec)
        for _ in range(trials):
            trial = threshold.next_trial(state)
            correct = rng.random() < observer.p_correct(trial.difference)
            state = threshold.update(
                state, trial, "first" if correct == trial.comparison_first else "second"
            )
        t0 = time.perf_counter()
        threshold.next_trial(state)
        samples.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(samples)


def store_answer_ms(trials: int, repeats: int) -> float:
    """Median wall time [ms] of the ``trials``-th answer of an adaptive session through
    :class:`SessionService` (rating commit + chooser + next trial appended), ``repeats`` sessions
    with different chooser seeds, rated by the interior surface plus noise."""
    from backend.store.service import SessionService

    text = (ROOT / "experiments/adaptive_best.toml").read_text(encoding="utf-8")
    text = text.replace("budget = 20", f"budget = {trials + 1}")
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(best, OptimizeSpec)
    interior = load_surface(ROOT / "experiments/surfaces/interior.csv", tuple(best.parameters))
    rate = rater(best, NOISE_SD)
    samples = []
    with tempfile.TemporaryDirectory() as folder:
        experiments = Path(folder) / "experiments"
        (experiments / "adaptive").mkdir(parents=True)
        (experiments / "adaptive" / "adaptive_best.toml").write_text(text, encoding="utf-8")
        service = SessionService(Path(folder) / "data" / "crepitus.sqlite3", experiments)
        try:
            for r in range(repeats):
                rng = np.random.default_rng([9, r])
                view = service.create_session("adaptive_best", "P01", "experimenter", seed=r)
                sid = view.session_id
                for n in range(trials):
                    trial = service.start_trial(sid, "experimenter")
                    service.end_trial(sid, "experimenter")
                    assert trial.params is not None
                    stimulus = {s: trial.params.as_symbols()[s] for s in best.parameters}
                    value = rate(interior.mean(stimulus), rng)
                    t0 = time.perf_counter()
                    service.submit_rating(sid, trial.trial_id, value, f"k{r}-{n}", "participant")
                    if n == trials - 1:
                        samples.append((time.perf_counter() - t0) * 1000.0)
                assert service.get_session(sid).current_trial is not None  # the next one is ready
        finally:
            service.close()
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sessions", type=int, default=200, help="sessions per shipped surface")
    parser.add_argument("--random", type=int, default=6, help="random surfaces")
    parser.add_argument("--random-sessions", type=int, default=60, help="sessions per random one")
    parser.add_argument(
        "--family", default=",".join(map(str, FAMILY_HELD_OUT)),
        help=f"seeded surface families, comma-separated (held out: {FAMILY_HELD_OUT}; "
        f"tuning: {FAMILY_TUNING})",
    )
    parser.add_argument("--family-surfaces", type=int, default=24, help="surfaces of the family")
    parser.add_argument("--family-sessions", type=int, default=60, help="sessions per one")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (surfaces)")
    parser.add_argument("--speed-repeats", type=int, default=7)
    parser.add_argument(
        "--only", choices=("all", "optimize", "threshold", "speed"), default="all",
        help="one part only (speed: the chooser timings, a minute instead of an hour)",
    )
    parser.add_argument(
        "--surfaces", default=None,
        help="comma-separated surfaces (paper, interior, random_N, family_F_N)",
    )
    args = parser.parse_args(argv)
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    limen = load_adaptive(ROOT / "experiments/threshold_t_smax.toml", LIMITS)
    assert isinstance(best, OptimizeSpec) and isinstance(limen, ThresholdSpec)
    symbols = tuple(best.parameters)
    space = ParameterSpace.of(best)
    report: dict[str, object] = {"noise_sd": NOISE_SD}
    wanted = None if args.surfaces is None else set(args.surfaces.split(","))
    if args.only in ("all", "optimize"):
        with tempfile.TemporaryDirectory() as folder:
            jobs: list[tuple[str, str, int]] = []
            for name in ("paper", "interior"):
                jobs.append((name, str(ROOT / f"experiments/surfaces/{name}.csv"), args.sessions))
            for seed in range(args.random):
                path = Path(folder) / f"random_{seed}.csv"
                write_surface(path, space, random_surface(seed, space))
                jobs.append((f"random_{seed}", str(path), args.random_sessions))
            families = [int(f) for f in args.family.split(",") if f]
            for family, index in itertools.product(families, range(args.family_surfaces)):
                key = f"family_{family}_{index}"
                path = Path(folder) / f"{key}.csv"
                surface = family_surface(family, index, space.dimension, paper_cells(best))
                write_surface(path, space, surface)
                jobs.append((key, str(path), args.family_sessions))
            if wanted is not None:
                jobs = [job for job in jobs if job[0] in wanted]
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                results = list(pool.map(_surface_targets, jobs))
        surfaces: dict[str, object] = dict(zip((job[0] for job in jobs), results, strict=True))
        report["optimize"] = surfaces
        summaries: dict[str, object] = {}
        for family in families:
            rows = [v for k, v in surfaces.items() if k.startswith(f"family_{family}_")]
            if not rows:
                continue
            met_20 = sum(bool(v["target_20_met"]) for v in rows)  # type: ignore[index]
            met_54 = sum(bool(v["target_54_met"]) for v in rows)  # type: ignore[index]
            summaries[str(family)] = {
                "surfaces": len(rows),
                "sessions_per_surface": args.family_sessions,
                "target_20_met": met_20,
                "target_54_met": met_54,
                "fraction_target_20_met": round(met_20 / len(rows), 3),
                "fraction_target_54_met": round(met_54 / len(rows), 3),
            }
        if summaries:
            report["optimize_family_summary"] = summaries
    if args.only in ("all", "threshold"):
        result = simulate_threshold(limen, Observer(0.05, 3.5), args.sessions, seed=1)
        report["threshold"] = {
            "recovered_40": result["recovered"],
            "median_threshold_error": round(result["median_threshold_error"], 4),
            "target_met": result["recovered"] >= 0.8,
        }
    if args.only not in ("all", "speed"):
        print(json.dumps(report, indent=1))
        return 0
    interior = load_surface(ROOT / "experiments/surfaces/interior.csv", symbols)
    report["chooser_ms"] = {
        "optimize_trial_20": round(chooser_ms(best, interior, 20, args.speed_repeats), 1),
        "optimize_trial_60": round(chooser_ms(best, interior, 60, args.speed_repeats), 1),
        "threshold_trial_20": round(threshold_chooser_ms(limen, 20, args.speed_repeats), 1),
        "threshold_trial_60": round(threshold_chooser_ms(limen, 60, args.speed_repeats), 1),
        "store_trial_20": round(store_answer_ms(20, args.speed_repeats), 1),
        "store_trial_60": round(store_answer_ms(60, args.speed_repeats), 1),
    }
    speeds = report["chooser_ms"]
    assert isinstance(speeds, dict)
    speeds["target_met"] = max(speeds["store_trial_20"], speeds["store_trial_60"]) <= 200.0
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
