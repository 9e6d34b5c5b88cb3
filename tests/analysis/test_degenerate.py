"""Degenerate but real data sets still give a report, never a traceback."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from backend.cli import main

LEVELS = {"T_k": [0.1, 0.15, 0.25], "T_smax": [0.5, 0.65, 0.8], "J": [0.0025, 0.01, 0.03]}


def _write(tmp_path: Path, n: int, rate: Callable[[int, float, float], float]) -> Path:
    rows = [
        {"participant": f"P{p}", "set": s, "T_k": tk, "T_smax": ts, "J": j, "k_r": 100,
         "rating": rate(p, ts, j)}
        for p in range(n) for s in (1, 2)
        for tk, ts, j in itertools.product(*LEVELS.values())
    ]
    path = tmp_path / "ratings.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


@pytest.mark.parametrize(
    ("name", "n", "rate", "expected_text"),
    [
        ("all_equal", 3, lambda p, ts, j: 2.0, "every rating is the same value"),
        ("separated", 4, lambda p, ts, j: 3.0 if ts == 0.8 else 1.0, "ordinal"),
        ("identical_raters", 2, lambda p, ts, j: 1.0 + (ts - 0.5) * 6, "mixed"),
    ],
)
def test_degenerate_ratings_still_report(
    tmp_path: Path, name: str, n: int, rate: Callable[[int, float, float], float],
    expected_text: str,
) -> None:
    csv = _write(tmp_path, n, rate)
    out = tmp_path / name
    assert main(["analyze", str(csv), "--out", str(out), "--resamples", "20"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_participants"] == n
    assert len(summary["ranking"]) == 27
    assert expected_text in (out / "report.html").read_text().lower()
