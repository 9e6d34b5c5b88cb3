"""``crepitus adaptive simulate`` end to end, as a subprocess, writing the issue's result keys."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BEST = ROOT / "experiments/adaptive_best.toml"
LIMEN = ROOT / "experiments/threshold_t_smax.toml"
PAPER = ROOT / "experiments/surfaces/paper.csv"


def crepitus(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "adaptive", *args],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )


def test_optimize_simulation_writes_the_specified_keys(tmp_path: Path) -> None:
    out = tmp_path / "result.json"
    result = crepitus(
        "simulate", "--experiment", str(BEST), "--surface", str(PAPER), "--noise-sd", "0.3",
        "--sessions", "2", "--seed", "1", "--trials", "10", "--out", str(out),
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert {"sessions", "trials_per_session", "recovered", "median_regret",
            "baseline_grid_median_regret", "per_session"} <= set(data)
    assert data["sessions"] == 2 and data["trials_per_session"] == 10
    assert len(data["per_session"]) == 2
    for session in data["per_session"]:
        assert set(session["recommendation"]) == {"T_k", "T_smax", "J"}
        assert session["true_mean"] <= data["true_best"] + 1e-9
    assert 0 <= data["recovered"] <= 1
    assert data["baseline_grid_trials"] == 54
    assert "wrote" in result.stdout


def test_threshold_simulation_writes_the_specified_keys(tmp_path: Path) -> None:
    out = tmp_path / "result.json"
    result = crepitus(
        "simulate", "--experiment", str(LIMEN), "--observer", "threshold=0.05,slope=3.5",
        "--sessions", "2", "--seed", "1", "--trials", "12", "--out", str(out),
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert {"sessions", "trials_per_session", "recovered", "median_threshold_error",
            "per_session"} <= set(data)
    assert data["trials_per_session"] == 12
    assert all(s["true_threshold"] == 0.05 for s in data["per_session"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--experiment", str(BEST), "--observer", "threshold=0.05,slope=3.5"],
         "is an optimize design: give --surface"),
        (["--experiment", str(LIMEN), "--observer", "threshold=0.05"],
         "--observer needs threshold=… and slope=…"),
        (["--experiment", str(LIMEN), "--observer", "alpha=1"], "'alpha=1' is not threshold="),
        (["--experiment", str(BEST), "--surface", str(PAPER), "--trials", "3"],
         "initial_trials (8) must not exceed budget (3)"),
        (["--experiment", str(BEST), "--surface", str(PAPER), "--damping", "0.01"],
         "k_r up to 100 N·m/rad is not passive"),
        (["--experiment", str(ROOT / "experiments/crepitus_rating.toml"), "--surface",
          str(PAPER)], "kind: this is a grid design"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    result = crepitus("simulate", *args, "--sessions", "1", "--out", str(tmp_path / "r.json"))
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_lab_sessions_export_and_analyze_end_to_end(tmp_path: Path) -> None:
    from backend.store.service import SessionService
    from tests.utils.adaptive_lab import QUICK, adaptive_experiments, rating_of

    experiments = adaptive_experiments(tmp_path / "experiments", budget=5, initial_trials=3)
    data = tmp_path / "data"
    service = SessionService(data / "crepitus.sqlite3", experiments)
    for n, code in enumerate(("P01", "P02")):
        sid = service.create_session(QUICK, code, "experimenter", seed=n).session_id
        for k in range(5):
            trial = service.start_trial(sid, "experimenter")
            service.end_trial(sid, "experimenter")
            value = rating_of(trial.params.as_symbols())
            service.submit_rating(sid, trial.trial_id, value, f"key-{n}-{k}", "participant")
    service.close()
    export = tmp_path / "lab.adaptive.json"
    made = crepitus("export", "--data", str(data), "--out", str(export))
    assert made.returncode == 0, made.stderr
    assert "2 adaptive session(s)" in made.stdout
    sessions = json.loads(export.read_text())["sessions"]
    assert [s["participant"] for s in sessions] == ["P01", "P02"]
    assert all(len(s["state"]["history"]) == 5 for s in sessions)
    again = crepitus("export", "--data", str(data), "--out", str(export))
    assert again.returncode != 0 and "never overwritten" in again.stderr
    report = subprocess.run(
        [sys.executable, "-m", "backend.cli", "analyze", str(export), "--out",
         str(tmp_path / "report")],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert report.returncode == 0, report.stderr
    summary = json.loads((tmp_path / "report/summary.json").read_text())["adaptive"][QUICK]
    assert set(summary["participants"]) == {"P01", "P02"}
    assert summary["group"]["answers"] == 10


def test_analyze_on_a_data_folder_separates_adaptive_from_grid_sessions(tmp_path: Path) -> None:
    from backend.store.service import SessionService
    from tests.utils.adaptive_lab import QUICK, adaptive_experiments, rating_of

    experiments = adaptive_experiments(tmp_path / "experiments", budget=4, initial_trials=3)
    data = tmp_path / "data"
    service = SessionService(data / "crepitus.sqlite3", experiments)
    for experiment, code in ((QUICK, "P01"), ("crepitus_rating", "P02")):
        sid = service.create_session(experiment, code, "experimenter", seed=4).session_id
        k = 0
        while service.get_session(sid).current_trial is not None:
            trial = service.start_trial(sid, "experimenter")
            service.end_trial(sid, "experimenter")
            value = rating_of(trial.params.as_symbols())
            service.submit_rating(sid, trial.trial_id, value, f"key-{code}-{k}", "participant")
            k += 1
    service.close()
    report = subprocess.run(
        [sys.executable, "-m", "backend.cli", "analyze", str(data), "--out", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    assert report.returncode == 0, report.stderr
    adaptive = json.loads((tmp_path / "r/adaptive/summary.json").read_text())["adaptive"]
    assert list(adaptive) == [QUICK] and adaptive[QUICK]["group"]["answers"] == 4
    grid = json.loads((tmp_path / "r/summary.json").read_text())
    text = json.dumps(grid)
    assert "P02" in text and "P01" not in text  # the grid analysis saw the grid session only


@pytest.mark.parametrize(
    "args",
    [
        ["--experiment", str(LIMEN), "--observer", "alpha=1"],
        ["--experiment", str(BEST), "--observer", "threshold=0.05,slope=3.5"],
        ["--experiment", str(BEST), "--surface", str(PAPER), "--damping", "0.01"],
    ],
)
def test_bad_input_is_told_before_the_simulation_is_loaded(args: list[str]) -> None:
    # The simulation imports scikit-learn and questplus (seconds); bad input needs neither.
    probe = (
        "import sys\n"
        "from backend.cli import main\n"
        f"code = main(['adaptive', 'simulate', *{args!r}, '--out', 'unused.json'])\n"
        "print(code, 'sklearn' in sys.modules, 'questplus' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            timeout=300, cwd=ROOT)
    assert result.stdout.split() == ["2", "False", "False"], result.stdout + result.stderr
