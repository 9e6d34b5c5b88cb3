"""A composed model's trace: its per-component torque columns are read and plotted beside T."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from analysis import figures
from analysis.errors import AnalysisInputError
from analysis.traces import Trace, load_trace

HEADER = "t,phi_dot,torque,torque_commanded,phase,torque_crepitus,torque_rigidity\n"


def test_component_columns_are_read_by_name(tmp_path: Path) -> None:
    path = tmp_path / "composed.csv"
    path.write_text(HEADER + "0,1,0.9,0.9,stick,0.1,0.8\n0.001,1,0.7,0.7,slip,-0.1,0.8\n")
    trace = load_trace(path)
    assert list(trace.components) == ["crepitus", "rigidity"]  # not torque_commanded
    assert trace.components["crepitus"].tolist() == [0.1, -0.1]
    assert load_trace(_paper(tmp_path)).components == {}


def test_a_non_numeric_component_column_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + "0,1,0.9,0.9,stick,x,0.8\n")
    with pytest.raises(AnalysisInputError, match="trace column torque_crepitus must be numeric"):
        load_trace(path)


def test_the_trace_figure_draws_the_sum_and_each_component(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    drawn: list[Any] = []
    monkeypatch.setattr(figures, "png_bytes", lambda figure: drawn.append(figure) or b"")
    t = np.linspace(0, 1, 100)
    parts = {"crepitus": 0.2 * np.sin(9 * t), "rigidity": np.full(100, 0.8)}
    figures.trace_figure(Trace("c", t, np.cos(t), parts["crepitus"] + 0.8, t < 0.5, parts))
    figures.trace_figure(Trace("p", t, np.cos(t), np.sin(t), t < 0.5))
    composed, paper = (figure.axes[1] for figure in drawn)
    assert [line.get_label() for line in composed.get_lines()] == [
        "T (sum)", "crepitus", "rigidity"
    ]
    np.testing.assert_array_equal(composed.get_lines()[2].get_ydata(), parts["rigidity"])
    assert composed.get_legend() is not None
    assert len(paper.get_lines()) == 1 and paper.get_legend() is None
    assert "components: crepitus, rigidity" in drawn[0].axes[0].get_title()


def _paper(tmp_path: Path) -> Path:
    path = tmp_path / "paper.csv"
    path.write_text("t,phi_dot,torque,torque_commanded,phase\n0,1,0.8,0.8,1\n")
    return path
