from pathlib import Path

import numpy as np
import pytest

from backend.store.public import DB_FILENAME, default_data_dir, read_ratings, read_traces
from backend.store.rows import EXPORT_COLUMNS
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, run_to_rating


def test_read_ratings_matches_the_export_columns(tmp_path: Path) -> None:
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    a = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    b = service.create_session("crepitus_wide", "P02", "experimenter", seed=2)
    tid = run_to_rating(service, a.session_id)
    service.submit_rating(a.session_id, tid, 2.5, "k", "participant")
    service.start_trial(b.session_id, "experimenter")
    rows_from_folder = read_ratings(tmp_path)
    rows_from_file = read_ratings(tmp_path / DB_FILENAME)
    assert rows_from_folder == rows_from_file
    assert len(rows_from_folder) == 54 + 64
    assert all(tuple(row) == EXPORT_COLUMNS for row in rows_from_folder)
    rated = [r for r in rows_from_folder if r["status"] == "rated"]
    assert [(r["participant"], r["rating"], r["trial_id"]) for r in rated] == [("P01", 2.5, tid)]
    # a read does not recover or change anything: the running trial stays running
    assert service.get_session(b.session_id).trials[0].status.value == "running"
    service.close()


def test_read_ratings_of_a_missing_database(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no crepitus database"):
        read_ratings(tmp_path)


def test_default_data_dir_is_per_user() -> None:
    path = default_data_dir()
    assert path.is_absolute()
    assert "crepitus-lab" in str(path)


def _trace(n: int, speed: float) -> dict[str, np.ndarray]:
    t = np.arange(n) * 0.001  # s
    return {
        "t": t, "phi": speed * t, "phi_dot": np.full(n, speed), "theta": np.zeros(n),
        "torque": np.linspace(-0.5, 0.5, n), "command": np.zeros(n),
        "torque_commanded": np.linspace(-0.5, 0.5, n),
        "phase": (np.arange(n) % 2).astype(np.int8), "flags": np.zeros(n, dtype=np.uint32),
    }


def test_read_traces_returns_stored_telemetry_with_its_trial(tmp_path: Path) -> None:
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    session = service.create_session("crepitus_rating", "P07", "experimenter", seed=3)
    first = run_to_rating(service, session.session_id)
    service.save_telemetry(first, _trace(50, 0.4))
    service.submit_rating(session.session_id, first, 2.0, "k1", "participant")
    second = run_to_rating(service, session.session_id)
    service.save_telemetry(second, _trace(80, -0.2))
    expected_params = service.get_session(session.session_id).trials[0].params.as_symbols()
    service.close()

    traces = read_traces(tmp_path)
    assert [t.trial_id for t in traces] == [first, second]
    assert traces[0].participant == "P07" and traces[0].status == "rated"
    assert traces[1].status == "awaiting_rating"
    assert traces[0].params == expected_params
    assert len(traces[1].columns["t"]) == 80
    assert float(traces[1].columns["phi_dot"][0]) == -0.2
    assert [t.trial_id for t in read_traces(tmp_path / DB_FILENAME, [second])] == [second]


def test_read_traces_names_a_trial_without_telemetry(tmp_path: Path) -> None:
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    session = service.create_session("crepitus_rating", "P08", "experimenter", seed=3)
    stored = run_to_rating(service, session.session_id)
    service.save_telemetry(stored, _trace(10, 0.1))
    service.close()
    with pytest.raises(FileNotFoundError, match=rf"no stored trace for trial\(s\) nope.*{stored}"):
        read_traces(tmp_path, ["nope"])
