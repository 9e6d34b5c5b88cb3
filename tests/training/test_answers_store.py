"""Answers in the store (issue 13): a whole practice and exam class through SessionService on a
real SQLite file, the answers export, ``crepitus analyze`` on it, and the guarantees of ratings:
acknowledged only after the commit (they survive SIGKILL), immutable, audited."""

from __future__ import annotations

import csv
import json
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from backend.cli import main
from backend.store.public import ANSWER_COLUMNS, read_answers
from backend.store.service import SessionService
from backend.study.design import load_design
from backend.study.errors import InvalidInput
from tests.store.helpers import EXPERIMENTS, StepClock, run_to_rating

CREPITUS = load_design(EXPERIMENTS / "training_crepitus.toml")
MAS = load_design(EXPERIMENTS / "spasticity_mas.toml")


def _answer_for(truth: dict[str, object], right: bool) -> dict[str, object]:
    """An answer that is right or wrong on the crepitus question; where / direction right."""
    present = truth["crepitus"] == "present"
    given: dict[str, object] = {"crepitus": "present" if present == right else "absent"}
    if present and right:
        given["where"] = truth["where"]
        given["direction"] = truth["direction"]
    return given


def test_a_class_exports_every_answer_and_analyze_recovers_the_counts(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    service = SessionService(data / "crepitus.sqlite3", EXPERIMENTS, clock=StepClock())
    right_by_trainee: dict[str, int] = {}
    for trainee, mode in (("T1", "practice"), ("T1", "exam"), ("T2", "practice")):
        view = service.create_session("training_crepitus", trainee, "experimenter", 7, mode)
        sid = view.session_id
        for number in range(CREPITUS.trial_count):
            trial_id = run_to_rating(service, sid)
            trial = next(t for t in service.get_session(sid).trials if t.trial_id == trial_id)
            truth = dict(CREPITUS.spec.cases[trial.combination].truth)
            right = (number + len(trainee)) % 3 != 0
            right_by_trainee[trainee] = right_by_trainee.get(trainee, 0) + right
            service.submit_answers(
                sid, trial_id, _answer_for(truth, right), f"k-{trial_id}", "participant"
            )
    rows = read_answers(data)
    assert len(rows) == 3 * CREPITUS.trial_count * 4  # four questions per case
    assert {r["session_index"] for r in rows if r["participant"] == "T1"} == {1, 2}
    crepitus_rows = [r for r in rows if r["question"] == "crepitus"]
    for trainee, right in right_by_trainee.items():
        assert sum(r["correct"] for r in crepitus_rows if r["participant"] == trainee) == right
    # The truth follows the case, the preset is the file's, the note is never scored.
    for row in rows:
        case = next(c for c in CREPITUS.spec.cases if c.id == row["case"])
        assert row["preset"] == case.preset
        if row["question"] == "note":
            assert row["correct"] is None and row["answer"] is None
    # crepitus export writes the answers CSV beside the ratings CSV; crepitus analyze reads it.
    out = tmp_path / "export"
    assert main(["export", "--data", str(data), "--out", str(out)]) == 0
    answers_files = sorted(out.glob("*_answers*.csv"))
    assert len(answers_files) == 3
    with answers_files[0].open(encoding="utf-8") as handle:
        assert tuple(next(csv.reader(handle))) == ANSWER_COLUMNS
    report = tmp_path / "report"
    assert main(["analyze", *map(str, answers_files), "--out", str(report)]) == 0
    summary = json.loads((report / "summary.json").read_text())
    accuracy = summary["training"]["accuracy"]
    per_question = {q["question"]: q for q in accuracy["per_question"]}
    assert per_question["crepitus"]["n"] == 3 * CREPITUS.trial_count
    assert per_question["crepitus"]["correct"] == sum(right_by_trainee.values())
    assert set(summary["modes"]) == {"practice", "exam"}
    service.close()
    # crepitus analyze on the data folder itself gives the same training analysis.
    folder_report = tmp_path / "folder-report"
    assert main(["analyze", str(data), "--out", str(folder_report)]) == 0
    from_folder = json.loads((folder_report / "training" / "summary.json").read_text())
    assert from_folder["training"]["accuracy"] == accuracy


def test_grading_answers_are_scored_against_the_intended_grade(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    service = SessionService(data / "crepitus.sqlite3", EXPERIMENTS, clock=StepClock())
    grades = MAS.spec.questions[0].options
    for clinician, shift in (("C1", 0), ("C2", 1)):
        sid = service.create_session("spasticity_mas", clinician, "experimenter", 3).session_id
        for number in range(MAS.trial_count):
            trial_id = run_to_rating(service, sid)
            service.submit_answers(
                sid, trial_id, {"mas": grades[(number + shift) % 6]}, f"k{clinician}{number:07d}",
                "participant",
            )
    service.close()
    rows = [r for r in read_answers(data) if r["question"] == "mas"]
    assert {r["mode"] for r in rows} == {"grading"}
    assert all(r["levels"] == "0|1|1+|2|3|4" for r in rows)
    assert all(r["correct"] == int(r["answer"] == r["truth"]) for r in rows)
    assert sorted({r["case"] for r in rows}) == ["mas-0", "mas-1", "mas-1plus", "mas-2", "mas-3"]
    # The analysis reports agreement with the intended grade and across the two clinicians.
    out = tmp_path / "export"
    assert main(["export", "--data", str(data), "--out", str(out)]) == 0
    report = tmp_path / "report"
    assert main(["analyze", *map(str, sorted(out.glob("*_answers*.csv"))), "--out",
                 str(report)]) == 0
    training = json.loads((report / "summary.json").read_text())["training"]
    (kappa,) = training["weighted_kappa"]
    assert kappa["question"] == "mas" and kappa["n"] == len(rows)
    per_question = {q["question"]: q for q in training["accuracy"]["per_question"]}
    assert per_question["mas"]["correct"] == sum(r["correct"] for r in rows)
    (agreement,) = [c for c in training["clinician_consistency"] if c["question"] == "mas"]
    assert agreement["n_raters"] == 2 and agreement["n_cases"] == 5


def test_answers_are_audited_immutable_and_refused_in_the_wrong_mode(tmp_path: Path) -> None:
    db = tmp_path / "db.sqlite3"
    service = SessionService(db, EXPERIMENTS, clock=StepClock())
    sid = service.create_session("training_crepitus", "T9", "experimenter", 1).session_id
    trial_id = run_to_rating(service, sid)
    receipt = service.submit_answers(
        sid, trial_id, {"crepitus": "absent", "note": "  soft "}, "key-audited", "participant"
    )
    assert receipt.answers == {"crepitus": "absent", "note": "soft"}
    (entry,) = [a for a in service.audit_log(sid) if a.action == "submit_answers"]
    assert entry.after["answers"] == {"crepitus": "absent", "note": "soft"}
    assert entry.actor == "participant" and entry.trial_id == trial_id
    with pytest.raises(InvalidInput, match=r"^mode:"):
        service.create_session("crepitus_rating", "T9", "experimenter", 1, "exam")
    service.close()
    raw = sqlite3.connect(db)
    with pytest.raises(sqlite3.IntegrityError, match="never deleted"):
        raw.execute("DELETE FROM answers")
    with pytest.raises(sqlite3.IntegrityError, match="never changed"):
        raw.execute("UPDATE answers SET value_json = '\"present\"'")
    raw.close()


_WORKER = """
import sys
from pathlib import Path
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, run_to_rating
service = SessionService(Path(sys.argv[1]), EXPERIMENTS)
sid = sys.argv[2]
trial_id = run_to_rating(service, sid)
service.submit_answers(sid, trial_id, {"crepitus": "present", "where": [0.5, 1.2]},
                       "key-survives", "participant")
print("ACK", trial_id, flush=True)
sys.stdin.read()  # wait to be killed
"""


def test_an_acknowledged_answer_survives_sigkill(tmp_path: Path) -> None:
    db = tmp_path / "db.sqlite3"
    service = SessionService(db, EXPERIMENTS)
    sid = service.create_session("training_crepitus", "T5", "experimenter", 1).session_id
    service.close()
    with subprocess.Popen(
        [sys.executable, "-c", _WORKER, str(db), sid],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    ) as worker:
        assert worker.stdout is not None
        line = worker.stdout.readline().split()
        worker.send_signal(signal.SIGKILL)  # at once after the acknowledgement
        worker.wait(timeout=10)
    assert line[0] == "ACK", line
    reopened = SessionService(db, EXPERIMENTS)
    stored = reopened.session_answers(sid)[line[1]]
    assert stored["crepitus"].value == "present" and stored["where"].value == [0.5, 1.2]
    # The tablet's retry after the crash is replayed, not stored twice.
    again = reopened.submit_answers(
        sid, line[1], {"crepitus": "present", "where": [0.5, 1.2]}, "key-survives", "participant"
    )
    assert again.replayed
    assert len(reopened.session_answers(sid)[line[1]]) == 4
    reopened.close()
