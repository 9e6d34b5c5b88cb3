"""``crepitus analyze`` on an answers CSV: summary.json's ``training`` key and the report."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from analysis.training.synthetic import Generated
from backend.cli import main

TRAINING_KEYS = {"accuracy", "confusion", "weighted_kappa", "clinician_consistency", "learning"}


def test_answers_csv_writes_the_training_summary_and_figures(
    tmp_path: Path, generated: Generated, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = tmp_path / "answers.csv"
    generated.frame.drop(columns=["session_index"]).to_csv(csv, index=False)
    out = tmp_path / "out"
    assert main(["analyze", str(csv), "--out", str(out)]) == 0
    assert str(out / "report.html") in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    training = summary["training"]
    assert set(training) == TRAINING_KEYS
    scored = generated.is_correct[~pd.isna(generated.is_correct)]
    assert training["accuracy"]["overall"]["n"] == len(scored)
    assert training["accuracy"]["overall"]["correct"] == int(scored.sum())
    assert [c["question"] for c in training["confusion"]] == ["symptom", "mas"]
    assert training["confusion"][1]["levels"] == ["0", "1", "1+", "2", "3", "4"]
    (kappa,) = training["weighted_kappa"]
    assert kappa["question"] == "mas" and set(kappa) >= {"n", "linear", "quadratic"}
    assert {c["question"] for c in training["clinician_consistency"]} == {"symptom", "mas"}
    assert training["learning"]["model"]["skipped_reason"] is None
    assert len(training["learning"]["per_trainee"]) == 6 * 4
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == ["confusion_mas.png", "confusion_symptom.png", "learning_curves.png"]
    html = (out / "report.html").read_text()
    assert len(re.findall(r'src="data:image/png;base64,', html)) == 3
    assert "http://" not in html and "https://" not in html
    table = pd.read_csv(out / "tables" / "confusion_mas.csv", dtype={"truth": str})
    assert table["truth"].tolist() == ["0", "1", "1+", "2", "3", "4"]
    assert table.drop(columns="truth").to_numpy().tolist() == training["confusion"][1]["matrix"]


def test_several_answers_files_are_one_class(tmp_path: Path, generated: Generated) -> None:
    paths = []
    for participant, rows in generated.frame.groupby("participant"):
        path = tmp_path / f"{participant}.csv"
        rows.to_csv(path, index=False)
        paths.append(str(path))
    out = tmp_path / "out"
    assert main(["analyze", *paths, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_participants"] == generated.frame["participant"].nunique()
    assert summary["n_answers"] == len(generated.frame)


def test_ratings_csv_has_no_training_key(tmp_path: Path) -> None:
    from analysis.synthetic import generate

    csv = tmp_path / "ratings.csv"
    generate().to_csv(csv, index=False)
    out = tmp_path / "out"
    assert main(["analyze", str(csv), "--out", str(out), "--resamples", "20"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "training" not in summary and summary["n_participants"] == 5


def test_bad_answers_are_one_line_exit_2(tmp_path: Path, generated: Generated,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    frame = generated.frame.copy()
    row = int(frame.index[frame["question"] == "symptom"][3])
    frame.loc[row, "answer"] = "tendinitis"
    csv = tmp_path / "bad.csv"
    frame.to_csv(csv, index=False)
    assert main(["analyze", str(csv), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"column answer holds 'tendinitis' in row(s) {row + 2}," in err
    assert "not an option of question 'symptom'" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_mixing_answers_and_ratings_is_refused(tmp_path: Path, generated: Generated,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from analysis.synthetic import generate

    answers, ratings = tmp_path / "a.csv", tmp_path / "r.csv"
    generated.frame.to_csv(answers, index=False)
    generate().to_csv(ratings, index=False)
    assert main(["analyze", str(answers), str(ratings), "--out", str(tmp_path / "o")]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["analyze", str(answers), "--out", str(tmp_path / "o"),
                 "--factors", "T_k"]) == 2
    assert "apply to ratings" in capsys.readouterr().err
