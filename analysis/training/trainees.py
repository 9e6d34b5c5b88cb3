"""The instructor's view of a class (issue 13): per trainee and for the whole class, from the
store's answers (:func:`backend.store.public.read_answers`) through this package's statistics.

Per trainee: accuracy overall and per question × truth (e.g. per symptom) with the 95 % Wilson
interval (:mod:`analysis.training.accuracy`), the confusion matrix of each categorical question
(:mod:`analysis.training.confusion`), weighted kappa of each ordinal question against the truth
(:mod:`analysis.training.kappa`), the median time per case (from the trial's end to the commit of
its answers, s) and the learning curve across sessions (:mod:`analysis.training.learning`).
The class view ranks the cases by how often they are answered wrongly, with the wrong answer
given most. Only trainees' answers (practice and exam) count; NaN is returned as None.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.training.accuracy import Proportion, accuracy
from analysis.training.answers import TRAINEE_MODES, Answers, validate_answers
from analysis.training.confusion import confusions
from analysis.training.kappa import weighted_kappas
from analysis.training.learning import learning_curve
from backend.store.public import read_answers


def _number(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _proportion(value: Proportion) -> dict[str, Any]:
    return {
        "n": value.n,
        "correct": value.correct,
        "rate": _number(value.rate),
        "ci95_low": _number(value.ci95_low),
        "ci95_high": _number(value.ci95_high),
    }


@dataclass(frozen=True)
class ClassView:
    """``trainees``: one summary per trainee code; ``cases``: the confused-cases ranking."""

    n_answers: int
    trainees: tuple[dict[str, Any], ...]
    cases: tuple[dict[str, Any], ...]


def _trainee(answers: Answers, participant: str) -> dict[str, Any]:
    frame = answers.frame
    mine = validate_answers(
        frame[frame["participant"] == participant], f"{answers.source}, trainee {participant}"
    )
    result = accuracy(mine)
    seconds = pd.to_numeric(
        mine.frame.drop_duplicates("trial_id")["answer_seconds"]
        if "trial_id" in mine.frame.columns else pd.Series([], dtype=float),
        errors="coerce",
    ).dropna()
    return {
        "participant": participant,
        "sessions": int(mine.frame["session_id"].nunique()),
        "accuracy": _proportion(result.overall),
        "per_truth": [
            {"question": t.question, "truth": t.truth, **_proportion(t.proportion)}
            for t in result.per_truth
        ],
        "confusion": [
            {"question": c.question, "levels": list(c.levels), "matrix": c.counts.tolist()}
            for c in confusions(mine)
        ],
        "weighted_kappa": [
            {"question": k.question, "n": k.n, "linear": _number(k.linear),
             "quadratic": _number(k.quadratic), "skipped_reason": k.skipped_reason}
            for k in weighted_kappas(mine)
        ],
        "seconds_per_case": float(seconds.median()) if len(seconds) else None,
        "curve": [
            {"session_index": p.session_index, "n": p.n, "correct": p.correct, "rate": p.rate}
            for p in learning_curve(mine.scored)
        ],
    }


def _cases(answers: Answers) -> tuple[dict[str, Any], ...]:
    scored = answers.scored
    ranked: list[dict[str, Any]] = []
    for (case, question), rows in scored.groupby(["case", "question"], sort=True):
        wrong = rows[rows["correct"] == 0.0]
        given = wrong.loc[wrong["answer"] != "", "answer"].value_counts()
        ranked.append({
            "case": str(case),
            "question": str(question),
            "truth": str(rows["truth"].iloc[0]),
            "n": len(rows),
            "wrong": len(wrong),
            "wrong_rate": len(wrong) / len(rows),
            "most_given_wrong": None if given.empty else str(given.index[0]),
        })
    ranked.sort(key=lambda c: (-c["wrong_rate"], -c["n"], c["case"], c["question"]))
    return tuple(ranked)


def class_view_of(rows: Sequence[dict[str, object]], source: str) -> ClassView:
    """The class view of answer rows (the answers-CSV columns); trainees in code order."""
    frame = pd.DataFrame(list(rows))
    if frame.empty:
        return ClassView(0, (), ())
    frame = frame[frame["mode"].isin(TRAINEE_MODES)]
    if frame.empty:
        return ClassView(0, (), ())
    answers = validate_answers(frame, source)
    participants = sorted(answers.frame["participant"].unique())
    return ClassView(
        n_answers=len(answers.frame),
        trainees=tuple(_trainee(answers, str(p)) for p in participants),
        cases=_cases(answers),
    )


def class_view(data: Path) -> ClassView:
    """The class view of every trainee answer in a data folder or database file."""
    return class_view_of(read_answers(data), str(data))
