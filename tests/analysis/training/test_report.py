"""The training report folder when models cannot run or sections have nothing to show."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from analysis.training.answers import validate_answers
from analysis.training.pipeline import analyze_answers
from analysis.training.report import write_training_report


def _rows(mode: str, answers: list[tuple[str, str, str]]) -> pd.DataFrame:
    return pd.DataFrame([
        {"participant": who, "session_id": f"{who}-1", "mode": mode, "case": case,
         "question": "dir", "question_type": "direction", "truth": "both", "answer": answer,
         "correct": int(answer == "both") if mode != "grading" else "",
         "answer_time": f"2026-12-13T10:{i:02d}:00Z"}
        for i, (who, case, answer) in enumerate(answers)
    ]).assign(truth=lambda f: f["truth"].where(f["mode"] != "grading", ""))


def test_all_correct_states_why_the_model_is_not_fitted(tmp_path: Path) -> None:
    frame = _rows("practice", [("T1", "c1", "both"), ("T2", "c1", "both"),
                               ("T1", "c2", "both")])
    data = write_training_report(analyze_answers(validate_answers(frame, "perfect")), tmp_path)
    model = data["training"]["learning"]["model"]
    assert model["skipped_reason"].startswith("every scored answer is correct")
    assert model["slope_per_session"] is None  # NaN written as null
    json.loads((tmp_path / "summary.json").read_text())  # strict JSON, no NaN
    html = (tmp_path / "report.html").read_text()
    assert "Mixed model not fitted: every scored answer is correct" in html
    assert "No ordinal grade questions." in html and "No answers in grading mode." in html


def test_grading_only_has_no_learning_curve(tmp_path: Path) -> None:
    frame = _rows("grading", [("A", "c1", "both"), ("B", "c1", "both"), ("A", "c2", "flexion"),
                              ("B", "c2", "extension")])
    data = write_training_report(analyze_answers(validate_answers(frame, "grading")), tmp_path)
    training = data["training"]
    assert training["learning"]["per_trainee"] == []
    assert training["accuracy"]["overall"]["n"] == 0
    (entry,) = training["clinician_consistency"]
    assert entry["n_cases"] == 2 and entry["icc2_1"] is None
    assert training["confusion"][0]["n"] == 0  # no truths in a grading study
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["confusion_dir.png"]
    html = (tmp_path / "report.html").read_text()
    assert "no scored practice or exam answers" in html
