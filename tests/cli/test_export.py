"""The ``crepitus export`` command (backend/cli/export.py)."""

import csv
from pathlib import Path

import pytest

from backend.cli import main
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, StepClock, make_columns, run_to_rating


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    data = tmp_path / "data"
    service = SessionService(data / DB_FILENAME, EXPERIMENTS, clock=StepClock())
    for participant in ("P01", "P02"):
        view = service.create_session("crepitus_rating", participant, "experimenter", seed=3)
        tid = run_to_rating(service, view.session_id)
        service.save_telemetry(tid, make_columns(50))
        service.submit_rating(view.session_id, tid, 2.0, f"k{participant}", "participant")
    service.close()
    return data


def test_export_all_sessions(
    data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["export", "--data", str(data_dir), "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "P01_crepitus_rating_2026-12-12.csv",
        "P02_crepitus_rating_2026-12-12.csv",
    ]
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == names
    with open(out / names[0], newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 54


def test_export_one_session_with_traces(data_dir: Path, tmp_path: Path) -> None:
    service = SessionService(data_dir / DB_FILENAME, EXPERIMENTS)
    session = service.list_sessions()[1]
    service.close()
    out = tmp_path / "out"
    code = main(
        [
            "export",
            "--data",
            str(data_dir),
            "--session",
            session.session_id,
            "--out",
            str(out),
            "--traces",
        ]
    )
    assert code == 0
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 2
    assert all(name.startswith("P02_crepitus_rating_") for name in files)
    assert any("_trial01_" in name for name in files)


def test_export_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data_dir: Path
) -> None:
    assert main(["export", "--data", str(tmp_path / "none")]) == 2
    assert "no database at" in capsys.readouterr().err
    assert main(["export", "--data", str(data_dir), "--session", "sX", "--out", str(tmp_path)]) == 2
    assert "no session 'sX'" in capsys.readouterr().err
