"""A true rating surface for simulation: ``SURFACE.csv`` read and interpolated multilinearly.

The CSV has one column per searched design parameter (paper symbols, their units) and a column
``mean`` (the true mean rating). Its rows must form a full grid: every combination of the
distinct values of each parameter column exactly once. Between grid points the mean is
interpolated multilinearly in the parameters' own units (``scipy.interpolate.
RegularGridInterpolator``). Pure and thread-safe once built.
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from backend.study.errors import DesignError


@dataclass(frozen=True)
class Surface:
    """The true mean rating over a grid of parameter values."""

    symbols: tuple[str, ...]
    axes: tuple[tuple[float, ...], ...]
    interpolator: RegularGridInterpolator
    source: str

    def mean(self, stimulus: dict[str, float]) -> float:
        """The true mean rating at one stimulus (paper symbol → value).

        Raises:
            ValueError: a parameter outside the surface's grid.
        """
        point = []
        for symbol, axis in zip(self.symbols, self.axes, strict=True):
            value = stimulus[symbol]
            if not axis[0] - 1e-12 <= value <= axis[-1] + 1e-12:
                raise ValueError(
                    f"{self.source}: {symbol}={value:g} is outside the surface's grid "
                    f"{axis[0]:g}…{axis[-1]:g}"
                )
            point.append(min(max(value, axis[0]), axis[-1]))
        return float(self.interpolator(np.array([point]))[0])

    def best(self, bounds: dict[str, tuple[float, ...]]) -> float:
        """The largest true mean over a box (symbol → (low, high)) or over levels
        (symbol → more than two values).

        A multilinear interpolant is largest at a vertex of some cell, so it is enough to
        evaluate the grid values inside the box together with the box's own ends.
        """
        per_axis: list[list[float]] = []
        for symbol, axis in zip(self.symbols, self.axes, strict=True):
            given = bounds[symbol]
            if len(given) > 2:
                per_axis.append(sorted(given))
                continue
            low, high = min(given), max(given)
            inside = [v for v in axis if low < v < high]
            per_axis.append(sorted({low, high, *inside}))
        return max(
            self.mean(dict(zip(self.symbols, point, strict=True)))
            for point in itertools.product(*per_axis)
        )


def load_surface(path: Path, symbols: tuple[str, ...]) -> Surface:
    """Read ``SURFACE.csv`` for a design searching ``symbols``.

    Raises:
        DesignError: unreadable file, a missing or extra column, a non-number, or rows that do
            not form a full grid; the message names the file, the row or column, and the rule.
    """
    source = str(path)
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError) as error:
        raise DesignError(f"{source}: cannot read the surface: {error}") from None
    expected = {*symbols, "mean"}
    header = set(rows[0]) if rows else set()
    if header != expected:
        raise DesignError(
            f"{source}: columns are {sorted(header)}; expected one per design parameter and "
            f"'mean': {sorted(expected)}"
        )
    values: list[list[float]] = []
    for number, row in enumerate(rows, start=2):
        try:
            parsed = [float(row[s]) for s in (*symbols, "mean")]
        except (TypeError, ValueError):
            raise DesignError(f"{source}: row {number}: every cell must be a number") from None
        if not all(math.isfinite(v) for v in parsed):
            raise DesignError(f"{source}: row {number}: every cell must be finite")
        values.append(parsed)
    table = np.array(values)
    axes = tuple(tuple(sorted(set(table[:, i].tolist()))) for i in range(len(symbols)))
    shape = tuple(len(axis) for axis in axes)
    if any(n < 2 for n in shape):
        raise DesignError(f"{source}: each parameter needs at least two grid values")
    if len(table) != math.prod(shape):
        raise DesignError(
            f"{source}: {len(table)} rows do not form a full grid of "
            f"{' × '.join(map(str, shape))} = {math.prod(shape)} combinations"
        )
    grid = np.full(shape, np.nan)
    for row in table:
        index = tuple(axis.index(v) for axis, v in zip(axes, row[:-1], strict=True))
        if not math.isnan(grid[index]):
            raise DesignError(f"{source}: combination {row[:-1].tolist()} appears twice")
        grid[index] = row[-1]
    interpolator = RegularGridInterpolator(axes, grid, method="linear")
    return Surface(symbols, axes, interpolator, source)
