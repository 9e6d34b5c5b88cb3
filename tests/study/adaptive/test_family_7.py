"""The held-out surface family 7 of the benchmark (``benchmarks/adaptive.py``,
``held_out_surface``): each shape is what it says, in the rating ranges of the other families."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest

from backend.study.adaptive.schema import OptimizeSpec
from benchmarks.adaptive import SHAPES_7, family_surface, paper_cells

GRID = np.array(list(itertools.product(np.linspace(0.0, 1.0, 11), repeat=3)))


@pytest.mark.parametrize("index", range(8))
def test_family_7_surfaces_have_the_stated_ranges(best_spec: OptimizeSpec, index: int) -> None:
    cells = paper_cells(best_spec)
    mean = family_surface(7, index, 3, cells)
    values = np.array([mean(u) for u in GRID])
    assert values.min() >= 1.0 and values.max() <= 3.0
    assert 2.3 <= values.max() <= 2.95
    assert 0.6 <= values.max() - values.min() <= 1.45
    # another seed (family 5, the same index) is another surface
    other = family_surface(5, index, 3, cells)
    assert any(abs(other(u) - mean(u)) > 0.05 for u in GRID)
    with pytest.raises(ValueError, match="paper grid"):
        family_surface(7, index, 3)


def test_family_7_shapes(best_spec: OptimizeSpec) -> None:
    cells = paper_cells(best_spec)
    fine = np.random.default_rng(3).uniform(0.0, 1.0, (6000, 3))
    for index, shape in enumerate(SHAPES_7):
        mean = family_surface(7, index, 3, cells)
        values = np.array([mean(u) for u in fine])
        top, spread = values.max(), values.max() - values.min()
        if shape == "plateau_top":  # a small best region on a large near-best one
            assert np.mean(values >= top - 0.1 * spread) < 0.03
            assert np.mean(values >= top - 0.5 * spread) > 0.1
        if shape == "off_cell":  # no paper cell is the optimum, one is near it
            best_cell = max(mean(c) for c in cells)
            assert best_cell < top - 0.01
            assert best_cell > top - 0.35 * spread
        if shape == "product":  # not additive: interactions the main effects leave over
            assert interaction_share(mean) > 0.03
            assert interaction_share(family_surface(1, 4, 3)) < 0.01  # an additive one, for scale


def interaction_share(mean: Callable[[np.ndarray], float]) -> float:
    """The share of ``mean``'s variance over a 9³ grid of the box that its main effects (a
    three-way ANOVA's) leave unexplained."""
    axis = np.linspace(0.0, 1.0, 9)
    v = np.array([mean(np.array(p)) for p in itertools.product(axis, repeat=3)]).reshape(9, 9, 9)
    m = v.mean()
    main = (
        v.mean(axis=(1, 2))[:, None, None]
        + v.mean(axis=(0, 2))[None, :, None]
        + v.mean(axis=(0, 1))[None, None, :]
        - 2 * m
    )
    return float(np.mean((v - main) ** 2) / np.mean((v - m) ** 2))
