"""A real database built through backend.store, analysed through its public read function."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from analysis.pipeline import analyze
from analysis.ratings import load_ratings
from backend.cli import main
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from backend.study.states import SessionState

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


def _rating(max_static_torque: float, inertia: float, offset: float) -> float:
    """Planted: higher T_smax (N·m) and lower J (kg·m²) rate higher."""
    value = 1.2 + (max_static_torque - 0.5) * 4.0 + (0.03 - inertia) * 15.0 + offset
    return round(min(3.0, max(1.0, value)) * 20) / 20


def _run(service: SessionService, participant: str, offset: float, trials: int | None) -> None:
    view = service.create_session("crepitus_rating", participant, "experimenter", seed=7)
    done = 0
    while view.state is not SessionState.COMPLETED and (trials is None or done < trials):
        trial = service.start_trial(view.session_id, "experimenter")
        service.end_trial(view.session_id, "experimenter")
        value = _rating(trial.params.max_static_torque, trial.params.inertia, offset)
        if done == 0:
            service.save_telemetry(trial.trial_id, _telemetry())
        service.submit_rating(view.session_id, trial.trial_id, value, f"{participant}-{done}",
                              "participant")
        view = service.get_session(view.session_id)
        done += 1


def _telemetry() -> dict[str, np.ndarray]:
    t = np.arange(200) * 0.001  # s
    stick = (np.arange(200) // 20) % 2 == 0
    return {
        "t": t, "phi": 0.5 * t, "phi_dot": np.full(200, 0.5), "theta": np.zeros(200),
        "torque": np.where(stick, 0.6, 0.1), "command": np.zeros(200),
        "torque_commanded": np.where(stick, 0.6, 0.1),
        "phase": stick.astype(np.int8), "flags": np.zeros(200, dtype=np.uint32),
    }


@pytest.fixture
def data_folder(tmp_path: Path) -> Path:
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    try:
        _run(service, "T1", 0.0, None)
        _run(service, "T2", 0.2, None)
        _run(service, "T3", -0.1, 30)  # stopped early: 27 of set 1 and 3 of set 2
    finally:
        service.close()
    return tmp_path


def test_store_folder_is_analysed(data_folder: Path) -> None:
    ratings = load_ratings(data_folder)
    assert ratings.participants == ["T1", "T2", "T3"]
    assert len(ratings.frame) == 54 + 54 + 30
    result = analyze(ratings, n_resamples=100)
    assert result.layout.factors == ("T_k", "T_smax", "J")
    assert result.anova.row("T_smax").p < 1e-6
    assert result.ranking[0].params["T_smax"] == 0.8
    assert {c.participant for c in result.incomplete_cells} == {"T3"}


def test_cli_reads_the_database_file(data_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert main(["analyze", str(data_folder / DB_FILENAME), "--out", str(out),
                 "--resamples", "50"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_participants"] == 3
    assert summary["n_ratings"] == 138


def test_stored_telemetry_exported_then_plotted(data_folder: Path, tmp_path: Path) -> None:
    traces = tmp_path / "export"
    assert main(["export", "--data", str(data_folder), "--out", str(traces), "--traces"]) == 0
    trace_files = sorted(p for p in traces.rglob("*.csv") if "_trial" in p.name)
    assert len(trace_files) == 3  # the first trial of each participant carries telemetry
    out = tmp_path / "report"
    assert main(["analyze", str(data_folder), "--out", str(out), "--resamples", "20",
                 "--trace", str(trace_files[0])]) == 0
    figures = sorted(p.name for p in (out / "figures").glob("trace_*.png"))
    assert f"trace_{trace_files[0].stem}.png" in figures
