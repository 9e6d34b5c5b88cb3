"""Every training statistic on one answers table, and the ``training`` key of summary.json.

``training_summary`` has exactly the keys ``accuracy, confusion, weighted_kappa,
clinician_consistency, learning`` (docs/analysis.md, "Training"); NaN becomes ``null``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import pandas as pd

from analysis.summary import clean
from analysis.training.accuracy import Accuracy, Proportion, accuracy
from analysis.training.answers import Answers
from analysis.training.confusion import Confusion, confusions
from analysis.training.consistency import Consistency, consistencies
from analysis.training.kappa import WeightedKappa, weighted_kappas
from analysis.training.learning import Learning, learning


@dataclass(frozen=True)
class TrainingAnalysis:
    answers: Answers
    accuracy: Accuracy
    confusion: tuple[Confusion, ...]
    weighted_kappa: tuple[WeightedKappa, ...]
    clinician_consistency: tuple[Consistency, ...]
    learning: Learning


def analyze_answers(answers: Answers) -> TrainingAnalysis:
    return TrainingAnalysis(answers, accuracy(answers), confusions(answers),
                            weighted_kappas(answers), consistencies(answers), learning(answers))


def _proportion(value: Proportion) -> dict[str, Any]:
    return {"n": value.n, "correct": value.correct, "rate": value.rate,
            "ci95": [value.ci95_low, value.ci95_high]}


def training_summary(analysis: TrainingAnalysis) -> dict[str, Any]:
    acc = analysis.accuracy
    result = {
        "accuracy": {
            "interval": "95 % Wilson score interval",
            "overall": _proportion(acc.overall),
            "per_question": [{"question": q.question, "question_type": q.question_type,
                              **_proportion(q.proportion)} for q in acc.per_question],
            "per_truth": [{"question": t.question, "truth": t.truth,
                           **_proportion(t.proportion)} for t in acc.per_truth],
        },
        "confusion": [
            {"question": c.question, "question_type": c.question_type, "levels": list(c.levels),
             "rows": "truth", "columns": "answer", "matrix": c.counts.tolist(), "n": c.n,
             "unanswered": c.unanswered}
            for c in analysis.confusion
        ],
        "weighted_kappa": [asdict(k) for k in analysis.weighted_kappa],
        "clinician_consistency": [asdict(c) for c in analysis.clinician_consistency],
        "learning": {
            "per_trainee": [asdict(p) for p in analysis.learning.curve],
            "model": asdict(analysis.learning.model),
        },
    }
    cleaned: dict[str, Any] = clean(result)
    return cleaned


def summary(analysis: TrainingAnalysis) -> dict[str, Any]:
    """The whole ``summary.json`` of an answers input."""
    frame = analysis.answers.frame
    return {
        "source": analysis.answers.source,
        "n_rows_read": analysis.answers.n_rows_read,
        "n_answers": len(frame),
        "n_scored": len(analysis.answers.scored),
        "n_participants": int(frame["participant"].nunique()),
        "n_sessions": int(frame[["participant", "session_id"]].drop_duplicates().shape[0]),
        "modes": {str(k): int(v) for k, v in frame["mode"].value_counts().sort_index().items()},
        "questions": [asdict(q) for q in analysis.answers.questions.values()],
        "training": training_summary(analysis),
    }


def tables(analysis: TrainingAnalysis) -> dict[str, pd.DataFrame]:
    """Name → table, written as ``tables/<name>.csv``."""
    data = training_summary(analysis)
    acc = data["accuracy"]
    flat = [{"question": "(all)", "question_type": "", **acc["overall"]}, *acc["per_question"]]
    result = {
        "accuracy": _split_ci(pd.DataFrame(flat)),
        "accuracy_per_truth": _split_ci(pd.DataFrame(acc["per_truth"],
                                                     columns=["question", "truth", "n",
                                                              "correct", "rate", "ci95"])),
        "weighted_kappa": pd.DataFrame([asdict(k) for k in analysis.weighted_kappa],
                                       columns=list(WeightedKappa.__dataclass_fields__)),
        "clinician_consistency": pd.DataFrame(
            [asdict(c) for c in analysis.clinician_consistency],
            columns=list(Consistency.__dataclass_fields__)),
        "learning_curve": pd.DataFrame([asdict(p) for p in analysis.learning.curve],
                                       columns=["participant", "session_index", "n", "correct",
                                                "rate"]),
    }
    for matrix in analysis.confusion:
        table = pd.DataFrame(matrix.counts, index=pd.Index(matrix.levels, name="truth"),
                             columns=list(matrix.levels))
        result[f"confusion_{matrix.question}"] = table.reset_index()
    return result


def _split_ci(frame: pd.DataFrame) -> pd.DataFrame:
    ci = frame.pop("ci95")
    frame["ci95_low"] = [c[0] for c in ci]
    frame["ci95_high"] = [c[1] for c in ci]
    return frame
