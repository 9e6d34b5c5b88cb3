import csv
from pathlib import Path

import numpy as np
import pytest

from backend.store.service import SessionService
from backend.store.traces import REQUIRED_COLUMNS as COLUMNS
from backend.store.traces import read_trace, validate_columns, write_trace
from backend.study.errors import NotFound, StudyError
from tests.store.helpers import make_columns


def test_trace_round_trips_with_dtypes(tmp_path: Path) -> None:
    columns = make_columns(1000)
    path = tmp_path / "x" / "t1.npz"
    write_trace(path, validate_columns("t1", columns))
    back = read_trace(path)
    assert list(back) == list(COLUMNS)
    for name, array in columns.items():
        np.testing.assert_array_equal(back[name], array)
        assert back[name].dtype == COLUMNS[name]
    assert not list(path.parent.glob("*.partial"))


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ("drop", "missing \\['flags'\\]"),
        ("badly named", "badly named \\['Speed!'\\]"),
        ("text", "column note must be numeric"),
        ("short", "equal lengths"),
        ("2d", "must be 1-D"),
    ],
)
def test_bad_columns_are_refused(change: str, words: str) -> None:
    columns = make_columns(10)
    if change == "drop":
        del columns["flags"]
    elif change == "badly named":
        columns["Speed!"] = np.zeros(10)
    elif change == "text":
        columns["note"] = np.array(["=1+1"] * 10)
    elif change == "short":
        columns["phi"] = np.zeros(9)
    else:
        columns["phi"] = np.zeros((5, 2))
    with pytest.raises(StudyError, match=words):
        validate_columns("t1", columns)


def test_service_stores_links_and_exports_a_trace(service: SessionService, tmp_path: Path) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    trial = service.start_trial(view.session_id, "experimenter")
    service.end_trial(view.session_id, "experimenter")
    columns = make_columns(2000)
    service.save_telemetry(trial.trial_id, columns)
    assert service.get_session(view.session_id).trials[0].has_telemetry
    np.testing.assert_array_equal(
        service.load_telemetry(trial.trial_id)["torque"], columns["torque"]
    )
    files = list((service.db_path.parent / "traces" / view.session_id).glob("*.npz"))
    assert [f.stem for f in files] == [trial.trial_id]
    with pytest.raises(StudyError, match="already stored"):
        service.save_telemetry(trial.trial_id, columns)
    out = service.export_trial_trace_csv(trial.trial_id, tmp_path / "out")
    assert out.name == f"P01_crepitus_rating_2026-12-12_trial01_{trial.trial_id}.csv"
    with open(out, newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == list(COLUMNS)
    assert len(rows) == 2001
    phase = rows[0].index("phase")
    assert rows[1][phase] == "stick" and rows[2][phase] == "slip"
    assert float(rows[2][0]) == pytest.approx(1e-3)
    second = service.export_trial_trace_csv(trial.trial_id, tmp_path / "out")
    assert second != out and second.name.endswith("_2.csv")


def test_unknown_trial_telemetry(service: SessionService) -> None:
    with pytest.raises(NotFound, match="no trial 'nope'"):
        service.save_telemetry("nope", make_columns(5))
    with pytest.raises(NotFound, match="no telemetry stored"):
        service.load_telemetry("nope")


def test_extra_numeric_columns_are_stored_read_and_exported(
    service: SessionService, tmp_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    trial = service.start_trial(view.session_id, "experimenter")
    columns = make_columns(20)
    columns["torque_commanded"] = np.linspace(-1.5, 1.5, 20)  # N·m, after saturation
    service.end_trial(view.session_id, "experimenter", trace=columns)
    back = service.load_telemetry(trial.trial_id)
    assert list(back) == [*COLUMNS, "torque_commanded"]
    np.testing.assert_array_equal(back["torque_commanded"], columns["torque_commanded"])
    out = service.export_trial_trace_csv(trial.trial_id, tmp_path)
    with open(out, newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0][-1] == "torque_commanded"
    assert float(rows[1][-1]) == -1.5  # a negative number stays a number, not a quoted text


def test_a_trace_without_an_extra_column_still_loads(tmp_path: Path) -> None:
    path = tmp_path / "old.npz"
    write_trace(path, validate_columns("t1", make_columns(5)))
    assert list(read_trace(path)) == list(COLUMNS)
