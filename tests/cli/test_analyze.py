"""The ``crepitus analyze`` command (backend/cli/analyze.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from backend.cli import main


def test_one_input(tmp_path: Path, paper_like_frame: pd.DataFrame,
                   capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "ratings.csv"
    paper_like_frame.to_csv(csv, index=False)
    trace = tmp_path / "trace.csv"
    trace.write_text("t,phi,phi_dot,theta,torque,phase\n0,0,1,0,0.8,stick\n0.1,0,1,0,0.1,slip\n"
                     "0.2,0,1,0,0.7,stick\n")
    out = tmp_path / "out"
    code = main(["analyze", str(csv), "--out", str(out), "--trace", str(trace),
                 "--resamples", "100", "--seed", "9"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bootstrap"] == summary["bootstrap"] | {"seed": 9, "n_resamples": 100}
    assert (out / "figures" / "trace_trace.png").exists()
    assert "report.html" in capsys.readouterr().out


def test_several_inputs_give_one_report_each_and_a_combined(
    tmp_path: Path, paper_like_frame: pd.DataFrame
) -> None:
    paths = []
    for participant, rows in paper_like_frame.groupby("participant"):
        path = tmp_path / f"{participant}_paper_27x2_2026-03-12.csv"
        rows.to_csv(path, index=False)
        paths.append(str(path))
    out = tmp_path / "out"
    assert main(["analyze", *paths[:3], "--out", str(out), "--resamples", "50",
                 "--factors", "T_smax,J"]) == 0
    combined = json.loads((out / "summary.json").read_text())
    assert combined["n_participants"] == 3
    assert combined["factors"] == ["T_smax", "J"]
    singles = sorted((out / "inputs").iterdir())
    assert [p.name for p in singles] == [Path(p).stem for p in paths[:3]]
    one = json.loads((singles[0] / "summary.json").read_text())
    assert one["n_participants"] == 1 and one["n_ratings"] == 54


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "the file is empty"),
        ("participant,set,T_k,T_smax,J,rating\nP1,1,0.1,0.5,0.01,2\n", "missing column(s) k_r"),
        ("participant,set,T_k,T_smax,J,k_r,rating\nP1,1,0.1,0.5,0.01,100,4\n", "out of range"),
        ("participant,set,T_k,T_smax,J,k_r,rating\nP1,1,low,0.5,0.01,100,2\n",
         "column T_k must be numeric"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path: Path, content: str, message: str,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    assert main(["analyze", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_unknown_factor(tmp_path: Path, paper_like_frame: pd.DataFrame,
                        capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "r.csv"
    paper_like_frame.to_csv(csv, index=False)
    assert main(["analyze", str(csv), "--out", str(tmp_path / "o"), "--factors", "T_k,mass"]) == 2
    assert "unknown factor 'mass'" in capsys.readouterr().err
    assert main(["analyze", str(csv), "--out", str(tmp_path / "o"), "--factors", "k_r"]) == 2
    assert "single value" in capsys.readouterr().err


def test_trace_from_crepitus_simulate(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    trace = tmp_path / "best.csv"
    assert main(["simulate", "--duration", "0.5", "--out", str(trace)]) == 0
    csv = tmp_path / "r.csv"
    paper_like_frame.to_csv(csv, index=False)
    out = tmp_path / "out"
    assert main(["analyze", str(csv), "--out", str(out), "--trace", str(trace),
                 "--resamples", "20"]) == 0
    assert (out / "figures" / "trace_best.png").read_bytes().startswith(b"\x89PNG")
    assert (out / "report.html").read_text().count('src="data:image/png;base64,') == 4
