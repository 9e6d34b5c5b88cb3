"""Reports plot the project's stored telemetry (Figs. 6 and 9) straight from the database."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from backend.cli import main
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from backend.study.states import SessionState

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


def _telemetry(speed: float) -> dict[str, np.ndarray]:
    n = 120
    t = np.arange(n) * 0.001  # s
    stick = (np.arange(n) // 15) % 2 == 0
    return {
        "t": t, "phi": speed * t, "phi_dot": np.full(n, speed), "theta": np.zeros(n),
        "torque": np.where(stick, 0.7, 0.1), "command": np.zeros(n),
        "torque_commanded": np.where(stick, 0.7, 0.1),
        "phase": stick.astype(np.int8), "flags": np.zeros(n, dtype=np.uint32),
    }


@pytest.fixture
def data_folder(tmp_path: Path) -> tuple[Path, list[str]]:
    """Two therapists; every trial of T1 stores telemetry. Ratings favour high T_smax, low J,
    and T_k = 0.1, so the best combination is unique."""
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    trial_ids: list[str] = []
    try:
        for participant, offset in (("T1", 0.0), ("T2", 0.1)):
            view = service.create_session("crepitus_rating", participant, "experimenter", seed=5)
            n = 0
            while view.state is not SessionState.COMPLETED:
                trial = service.start_trial(view.session_id, "experimenter")
                service.end_trial(view.session_id, "experimenter")
                p = trial.params
                value = 1.0 + 2.5 * (p.max_static_torque - 0.5) + 10 * (0.03 - p.inertia)
                value += 0.8 * (p.kinetic_torque == 0.1) + offset
                value = round(min(3.0, max(1.0, value)) * 20) / 20
                if participant == "T1":
                    service.save_telemetry(trial.trial_id, _telemetry(0.5 + 0.01 * n))
                    trial_ids.append(trial.trial_id)
                service.submit_rating(view.session_id, trial.trial_id, value,
                                      f"{participant}-{n}", "participant")
                view = service.get_session(view.session_id)
                n += 1
    finally:
        service.close()
    return tmp_path, trial_ids


def test_report_shows_the_best_combinations_stored_traces(
    data_folder: tuple[Path, list[str]], tmp_path: Path
) -> None:
    folder, _ = data_folder
    out = tmp_path / "report"
    assert main(["analyze", str(folder), "--out", str(out), "--resamples", "20"]) == 0
    figures = sorted((out / "figures").glob("trace_*.png"))
    assert len(figures) == 2  # T1 rated the best combination once per set
    assert all(f.name.startswith("trace_T1_set") for f in figures)
    assert {f.name.split("_")[2] for f in figures} == {"set1", "set2"}
    html = (out / "report.html").read_text()
    assert html.count("trace_T1_set") >= 2


def test_chosen_trials_are_plotted(data_folder: tuple[Path, list[str]], tmp_path: Path) -> None:
    folder, trial_ids = data_folder
    out = tmp_path / "report"
    chosen = [trial_ids[3], trial_ids[40]]
    assert main(["analyze", str(folder / DB_FILENAME), "--out", str(out), "--resamples", "20",
                 "--trial", chosen[0], "--trial", chosen[1]]) == 0
    names = sorted(f.name for f in (out / "figures").glob("trace_*.png"))
    assert len(names) == 2
    assert all(any(trial_id in name for name in names) for trial_id in chosen)


def test_unknown_trial_is_a_clear_error(
    data_folder: tuple[Path, list[str]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = data_folder
    code = main(["analyze", str(folder), "--out", str(tmp_path / "r"), "--trial", "missing"])
    assert code == 2
    assert "no stored trace for trial(s) missing" in capsys.readouterr().err


def test_trial_needs_a_store_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "ratings.csv"
    csv.write_text("participant,set,T_k,T_smax,J,k_r,rating\nP1,1,0.1,0.5,0.01,100,2\n")
    assert main(["analyze", str(csv), "--out", str(tmp_path / "r"), "--trial", "x"]) == 2
    assert "--trial reads stored telemetry" in capsys.readouterr().err
