from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from analysis.errors import AnalysisInputError
from analysis.traces import load_trace


def test_words_and_numbers_for_phase(tmp_path: Path) -> None:
    words = tmp_path / "words.csv"
    words.write_text("t,phi,phi_dot,theta,torque,phase\n0,0,1,0,0.8,stick\n0.001,0,1,0,0.1,slip\n")
    numbers = tmp_path / "numbers.csv"
    numbers.write_text("t,phi_dot,torque,phase\n0,1,0.8,1\n0.001,1,0.1,0\n")
    for path in (words, numbers):
        trace = load_trace(path)
        assert trace.stick.tolist() == [True, False]
        assert np.allclose(trace.torque, [0.8, 0.1])
    assert load_trace(words).label == "words"


def test_bad_traces(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("t,torque,phase\n0,1,stick\n")
    with pytest.raises(AnalysisInputError, match="missing trace column"):
        load_trace(path)
    path.write_text("t,phi_dot,torque,phase\n0,1,0.5,sticky\n")
    with pytest.raises(AnalysisInputError, match="stick/slip or 1/0, got sticky"):
        load_trace(path)
    with pytest.raises(AnalysisInputError, match="not found"):
        load_trace(tmp_path / "none.csv")
