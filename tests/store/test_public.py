from pathlib import Path

import pytest

from backend.store.public import DB_FILENAME, default_data_dir, read_ratings
from backend.store.rows import EXPORT_COLUMNS
from backend.store.service import SessionService
from tests.store.conftest import EXPERIMENTS, run_to_rating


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
