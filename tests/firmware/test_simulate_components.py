"""``crepitus simulate --renderer firmware`` with a render model: the C core's symptom library
writes the Python renderer's trace, per-component columns included."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from backend.study.presets import load_preset


def simulate(tmp_path: Path, renderer: str, *args: str) -> tuple[int, str, list[dict[str, str]]]:
    out = tmp_path / f"{renderer}.csv"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "simulate",
            *args,
            "--renderer",
            renderer,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if result.returncode != 0:
        return result.returncode, result.stderr, []
    with out.open() as handle:
        return 0, result.stderr, list(csv.DictReader(handle))


@pytest.mark.parametrize(
    ("preset", "drive"),
    [("crepitus-grinding", "sine"), ("spasticity-mas2", "hand"), ("rigidity-cogwheel", "hand")],
)
def test_the_firmware_renders_a_preset_as_the_python_renderer_does(
    firmware_build: Path, tmp_path: Path, preset: str, drive: str
) -> None:
    args = (
        "--preset",
        preset,
        "--drive",
        drive,
        "--center",
        "1.0",
        "--amplitude",
        "0.8",
        "--duration",
        "3",
        "--dt",
        "0.0005",
    )
    code, error, python = simulate(tmp_path, "python", *args)
    assert code == 0, error
    code, error, firmware = simulate(tmp_path, "firmware", *args)
    assert code == 0, error
    assert list(python[0]) == list(firmware[0])  # the same columns, per component too
    assert len(python) == len(firmware) == 6001
    model = load_preset(preset)
    for component in model.components:
        column = component.column
        assert column in firmware[0]
        py = np.array([float(row[column]) for row in python])
        fw = np.array([float(row[column]) for row in firmware])
        peak = component.spec.peak_torque(component.params)
        assert np.max(np.abs(py)) > 0.05 * peak, column  # the drive loads it
        assert np.sqrt(np.mean((py - fw) ** 2)) <= 0.01 * peak, column
    total_py = np.array([float(row["torque"]) for row in python])
    total_fw = np.array([float(row["torque"]) for row in firmware])
    assert np.sqrt(np.mean((total_py - total_fw) ** 2)) <= 0.01 * model.peak_torque()


def test_a_model_the_firmware_refuses_is_a_clear_cli_error(
    firmware_build: Path, tmp_path: Path
) -> None:
    # The CLI checks a model with render.validate first; this one passes it (float64 takes any
    # finite angle) but not the firmware's float32 bound of ±10⁶ on every value.
    model = tmp_path / "far.toml"
    model.write_text('[[component]]\nkind = "spasticity"\nrest_angle = 2e6\n')
    code, error, _ = simulate(tmp_path, "python", "--model", str(model), "--duration", "0.1")
    assert code == 0, error
    code, error, _ = simulate(tmp_path, "firmware", "--model", str(model), "--duration", "0.1")
    assert code != 0 and "Traceback" not in error
    assert "'spasticity' (spasticity): rest_angle = 2e+06 rad: out of the accepted range" in error
