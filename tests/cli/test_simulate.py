"""``crepitus simulate`` end to end, as a subprocess, as a researcher would run it."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest


def crepitus(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_constant_drive_writes_trace_and_plot(tmp_path: Path) -> None:
    out = tmp_path / "trace.csv"
    plot = tmp_path / "trace.png"
    result = crepitus(
        "simulate", "--params", "T_k=0.1,T_smax=0.8,J=0.0025,k_r=100", "--drive", "constant",
        "--velocity", "1.0", "--duration", "0.5", "--dt", "0.001", "--out", str(out),
        "--plot", str(plot),
    )
    assert result.returncode == 0, result.stderr
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 501
    assert {"t", "phi", "phi_dot", "theta", "torque", "phase"} <= set(rows[0])
    assert {row["phase"] for row in rows} == {"stick", "slip"}
    slip_torques = {float(row["torque"]) for row in rows if row["phase"] == "slip"}
    assert slip_torques == {0.1}
    assert max(float(row["torque"]) for row in rows) == pytest.approx(0.8, abs=0.011)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("drive", ["sine", "hand"])
def test_other_drives_run(tmp_path: Path, drive: str) -> None:
    out = tmp_path / "trace.csv"
    result = crepitus("simulate", "--drive", drive, "--duration", "0.3", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "wrote 301 samples" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--params", "T_k=0.9"], "T_k (kinetic_torque) must be < T_smax"),
        (["--params", "Tk=0.1"], "unknown symbol 'Tk' (accepted: J, k_r, T_k, T_smax)"),
        (["--params", "T_k=abc"], "T_k='abc' is not a number"),
        (["--params", "T_k"], "'T_k' is not SYMBOL=VALUE"),
        (["--duration", "-1"], "--duration must be a finite number > 0"),
        (["--dt", "nan"], "--dt must be a finite number > 0"),
        (["--drive", "robot"], "invalid choice: 'robot'"),
        (["--duration", "0.001", "--dt", "0.01"], "must not exceed --duration"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    result = crepitus("simulate", "--out", str(tmp_path / "x.csv"), *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_unwritable_output_is_a_clear_error(tmp_path: Path) -> None:
    result = crepitus("simulate", "--duration", "0.1", "--out", str(tmp_path / "no" / "x.csv"))
    assert result.returncode == 2
    assert "cannot write output" in result.stderr
