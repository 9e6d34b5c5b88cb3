"""``crepitus simulate --renderer firmware``: the C core renders, the trace CSV is the same."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def trace(tmp_path: Path, renderer: str, drive: str) -> list[dict[str, str]]:
    out = tmp_path / f"{renderer}-{drive}.csv"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "simulate",
            "--drive",
            drive,
            "--duration",
            "2",
            "--dt",
            "0.0001",
            "--renderer",
            renderer,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    with out.open() as handle:
        return list(csv.DictReader(handle))


@pytest.mark.parametrize("drive", ["constant", "hand"])
def test_the_firmware_renderer_writes_the_python_renderers_trace(
    firmware_build: Path, tmp_path: Path, drive: str
) -> None:
    python = trace(tmp_path, "python", drive)
    firmware = trace(tmp_path, "firmware", drive)
    assert list(python[0]) == list(firmware[0])  # same columns, same order
    assert len(python) == len(firmware) == 20_001
    assert {row["phase"] for row in firmware} == {"stick", "slip"}
    torque_py = np.array([float(row["torque"]) for row in python])
    torque_fw = np.array([float(row["torque"]) for row in firmware])
    agree = np.array([a["phase"] == b["phase"] for a, b in zip(python, firmware, strict=True)])
    assert agree.mean() > 0.99
    assert np.sqrt(np.mean((torque_py - torque_fw)[agree] ** 2)) < 0.008  # 1 % of T_smax


def test_an_unknown_renderer_is_refused(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "simulate",
            "--renderer",
            "verilog",
            "--out",
            str(tmp_path / "x.csv"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "--renderer" in result.stderr
