import csv
from pathlib import Path

from backend.store.rows import EXPORT_COLUMNS
from backend.store.service import SessionService
from tests.store.helpers import run_to_rating

REQUIRED = {"participant", "set", "T_k", "T_smax", "J", "k_r", "rating"}


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_long_format_csv_one_row_per_trial(service: SessionService, tmp_path: Path) -> None:
    view = service.create_session("crepitus_rating", "P07", "experimenter", seed=99)
    sid = view.session_id
    rated = run_to_rating(service, sid)
    service.submit_rating(sid, rated, 2.65, "k", "participant")
    voided = run_to_rating(service, sid)
    service.void_trial(sid, voided, "noise", "experimenter")
    service.start_trial(sid, "experimenter")
    service.interrupt_trial(sid, "e-stop", "system")
    path = service.export_session_csv(sid, tmp_path)
    assert path.name == "P07_crepitus_rating_2026-12-12.csv"
    rows = _read(path)
    assert tuple(rows[0]) == EXPORT_COLUMNS
    assert set(rows[0]) >= REQUIRED
    assert len(rows) == 55  # 54 planned + the re-queued attempt
    assert {r["participant"] for r in rows} == {"P07"}
    assert {r["session_id"] for r in rows} == {sid}
    assert {r["seed"] for r in rows} == {"99"}
    assert {r["experiment"] for r in rows} == {"crepitus_rating"}
    assert {r["experiment_version"] for r in rows} == {"1.0"}
    assert {r["k_r"] for r in rows} == {"100.0"}
    assert [r["overall_index"] for r in rows] == [str(i) for i in range(1, 56)]
    first, second, third = rows[0], rows[1], rows[2]
    assert (first["status"], first["rating"], first["set"], first["index_in_set"]) == (
        "rated",
        "2.65",
        "1",
        "1",
    )
    assert first["rating_time"] and first["trial_start"] and first["trial_end"]
    scale = service.experiment_design("crepitus_rating").scale  # each row says what it means
    cells = {(r["scale_min"], r["scale_max"], r["scale_step"]) for r in rows}
    assert cells == {(str(scale.minimum), str(scale.maximum), str(scale.step))}
    assert (second["status"], second["rating"], second["reason"]) == ("voided", "", "noise")
    assert (third["status"], third["reason"]) == ("interrupted", "e-stop")
    params = view.trials[0].params
    assert float(first["T_k"]) == params.kinetic_torque
    assert float(first["T_smax"]) == params.max_static_torque
    assert float(first["J"]) == params.inertia
    retry = next(r for r in rows if r["repeat_of"] == third["trial_id"])
    assert (retry["set"], retry["index_in_set"], retry["status"]) == ("1", "28", "pending")


def test_exports_never_overwrite(service: SessionService, tmp_path: Path) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    first = service.export_session_csv(view.session_id, tmp_path)
    content = first.read_text()
    second = service.export_session_csv(view.session_id, tmp_path)
    third = service.export_session_csv(view.session_id, tmp_path)
    assert [first.name, second.name, third.name] == [
        "P01_crepitus_rating_2026-12-12.csv",
        "P01_crepitus_rating_2026-12-12_2.csv",
        "P01_crepitus_rating_2026-12-12_3.csv",
    ]
    assert first.read_text() == content


FORMULAS = ["=HYPERLINK(\"http://x.example\",\"click\")", "+cmd|' /C calc'!A0", "@SUM(A1:A9)",
            "-2+3", "\t=1+1", "\r=1+1"]  # fmt: skip


def test_formulas_in_notes_and_reasons_reach_the_csv_as_text(
    service: SessionService, tmp_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    sid = view.session_id
    for trial, text in zip(view.trials, FORMULAS, strict=False):
        service.add_note(sid, trial.trial_id, text, "experimenter")
        service.void_trial(sid, trial.trial_id, text, "experimenter")
    rows = _read(service.export_session_csv(sid, tmp_path))
    for row, text in zip(rows, FORMULAS, strict=False):
        stored = text.strip()  # stored stripped: "\t=1+1" becomes "=1+1", still neutralised
        assert row["reason"] == "'" + stored
        assert row["notes"] == row["reason"]
        assert not row["reason"].startswith(("=", "+", "-", "@", "\t", "\r"))
    # the database keeps the raw text
    stored_reasons = [t.reason for t in service.get_session(sid).trials[: len(FORMULAS)]]
    assert stored_reasons == [text.strip() for text in FORMULAS]
    notes = [n.text for t in service.get_session(sid).trials[: len(FORMULAS)] for n in t.notes]
    assert notes == [text.strip() for text in FORMULAS]


def test_numeric_columns_stay_numbers_and_text_is_quoted_by_type() -> None:
    from backend.store.files import csv_cell

    assert csv_cell(-0.35) == -0.35  # a negative angle in a numeric column is not a formula
    assert csv_cell(-2) == -2
    assert csv_cell("-2+3") == "'-2+3"
    assert csv_cell("\t=1+1") == "'\t=1+1"
    assert csv_cell("P01") == "P01"
    assert (csv_cell(None), csv_cell(True), csv_cell(False)) == ("", "true", "false")
