"""SURFACE.csv: multilinear interpolation, the exact best over a box, clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.study.adaptive.surface import load_surface
from backend.study.errors import DesignError
from tests.study.adaptive.conftest import SURFACES


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_multilinear_between_grid_points(tmp_path: Path) -> None:
    rows = ["a,b,mean", "0,0,1", "0,1,2", "1,0,3", "1,1,5"]
    surface = load_surface(_write(tmp_path / "s.csv", "\n".join(rows)), ("a", "b"))
    assert surface.mean({"a": 0.5, "b": 0.5}) == pytest.approx((1 + 2 + 3 + 5) / 4)
    assert surface.mean({"a": 1.0, "b": 0.25}) == pytest.approx(3.5)
    assert surface.best({"a": (0.0, 0.5), "b": (0.0, 1.0)}) == pytest.approx(3.5)
    with pytest.raises(ValueError, match=r"a=2 is outside the surface's grid 0…1"):
        surface.mean({"a": 2.0, "b": 0.0})


def test_paper_surface_holds_the_papers_best_cell() -> None:
    surface = load_surface(SURFACES / "paper.csv", ("T_k", "T_smax", "J"))
    assert surface.mean({"T_k": 0.1, "T_smax": 0.8, "J": 0.0025}) == pytest.approx(2.5)
    grid = [surface.mean({"T_k": a, "T_smax": b, "J": c})
            for a in (0.1, 0.15, 0.25) for b in (0.5, 0.65, 0.8) for c in (0.0025, 0.01, 0.03)]
    assert max(grid) == pytest.approx(2.5)
    assert surface.best({"T_k": (0.08, 0.3), "T_smax": (0.45, 1.0), "J": (0.002, 0.04)}) > 2.8


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a,mean\n0,1\n1,2", "columns are ['a', 'mean']; expected"),
        ("a,b,mean\n0,0,1\n0,1,x\n1,0,1\n1,1,1", "row 3: every cell must be a number"),
        ("a,b,mean\n0,0,1\n0,1,1\n1,0,1", "3 rows do not form a full grid of 2 × 2 = 4"),
    ],
)
def test_bad_surfaces_are_named(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DesignError, match=r"s\.csv: ") as caught:
        load_surface(_write(tmp_path / "s.csv", text), ("a", "b"))
    assert message in str(caught.value)
