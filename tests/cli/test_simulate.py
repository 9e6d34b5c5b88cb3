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


def test_params_path_adds_its_one_component_column(tmp_path: Path) -> None:
    out = tmp_path / "trace.csv"
    result = crepitus("simulate", "--drive", "constant", "--duration", "0.2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[-1] == "torque_crepitus"
    assert all(row["torque_crepitus"] == row["torque"] for row in rows)


def test_model_file_writes_one_torque_column_per_component(tmp_path: Path) -> None:
    model = tmp_path / "model.toml"
    model.write_text(
        '[[component]]\nkind = "crepitus"\nwindow = [0.4, 1.0]\ndirection = "flexion"\n'
        '[[component]]\nkind = "rigidity"\ntorque = 0.5\n'
        '[[component]]\nkind = "rigidity"\ntorque = 0.2\n'
    )
    out = tmp_path / "trace.csv"
    result = crepitus(
        "simulate", "--model", str(model), "--drive", "sine", "--center", "0.7",
        "--amplitude", "0.5", "--duration", "2", "--out", str(out), "--plot",
        str(tmp_path / "p.png"),
    )
    assert result.returncode == 0, result.stderr
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    parts = ["torque_crepitus", "torque_rigidity", "torque_rigidity_2"]
    assert list(rows[0])[-3:] == parts
    for row in rows:
        assert float(row["torque"]) == pytest.approx(sum(float(row[p]) for p in parts), abs=1e-8)
    phis = [float(row["phi"]) for row in rows]
    assert min(phis) == pytest.approx(0.2, abs=1e-3) and max(phis) == pytest.approx(1.2, abs=1e-3)
    # Crepitus acts only in its window and in flexion; the rigidity everywhere.
    outside = [r for r in rows if not 0.4 < float(r["phi"]) < 1.0 or float(r["phi_dot"]) <= 0]
    assert outside and all(float(r["torque_crepitus"]) == 0.0 for r in outside)
    assert max(abs(float(r["torque_rigidity"])) for r in outside) == pytest.approx(0.5)


@pytest.mark.parametrize("preset", ["spasticity-mas2", "crepitus-grinding"])
def test_presets_run_on_the_hand(tmp_path: Path, preset: str) -> None:
    out = tmp_path / "trace.csv"
    result = crepitus("simulate", "--preset", preset, "--duration", "0.5", "--out", str(out))
    assert result.returncode == 0, result.stderr
    with out.open() as handle:
        header = next(csv.reader(handle))
    assert header[:8] == ["t", "phi", "phi_dot", "theta", "torque", "phase", "command",
                          "hand_torque"]
    assert all(name.startswith("torque_") for name in header[8:]) and header[8:]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "nope"], "unknown preset 'nope' (available: contracture-firm,"),
        (["--preset", "x", "--params", "T_k=0.1"], "not allowed with argument"),
        (["--model", "/nonexistent/m.toml"], "--model: cannot read render model"),
        (["--center", "inf"], "--center must be a finite number"),
    ],
)
def test_bad_model_options_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    result = crepitus("simulate", "--out", str(tmp_path / "x.csv"), *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_bad_model_file_names_component_and_field(tmp_path: Path) -> None:
    model = tmp_path / "bad.toml"
    model.write_text('[[component]]\nkind = "rigidity"\ntorque = -1\n')
    result = crepitus("simulate", "--model", str(model), "--out", str(tmp_path / "x.csv"))
    assert result.returncode == 2
    assert "component 1 (rigidity): rigidity: torque [N·m] must be > 0, got -1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_model_too_stiff_for_the_period_is_refused(tmp_path: Path) -> None:
    model = tmp_path / "stiff.toml"
    model.write_text('[[component]]\nkind = "rigidity"\npresliding_stiffness = 2000\n')
    args = ["simulate", "--model", str(model), "--duration", "0.1", "--out",
            str(tmp_path / "x.csv")]
    refused = crepitus(*args, "--dt", "0.001")
    assert refused.returncode == 2
    assert "presliding_stiffness is too stiff for dt = 0.001 s" in refused.stderr
    assert crepitus(*args, "--dt", "0.0001").returncode == 0
