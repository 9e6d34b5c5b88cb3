"""Accuracy: the share of scored answers that were correct, with a 95 % Wilson interval.

Overall, per question and per question × case truth (e.g. how often a contracture is named
as such). Only answers with a ``correct`` value count; free-text notes and ungraded answers
are not scored. The Wilson score interval (statsmodels ``proportion_confint``) stays inside
0–1 and keeps its coverage for small n and rates near 0 or 1, unlike the normal interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from analysis.training.answers import Answers


@dataclass(frozen=True)
class Proportion:
    """``correct`` of ``n`` scored answers; ``rate`` and the interval are NaN when n = 0."""

    n: int
    correct: int
    rate: float
    ci95_low: float
    ci95_high: float


@dataclass(frozen=True)
class QuestionAccuracy:
    question: str
    question_type: str
    proportion: Proportion


@dataclass(frozen=True)
class TruthAccuracy:
    question: str
    truth: str
    proportion: Proportion


@dataclass(frozen=True)
class Accuracy:
    overall: Proportion
    per_question: tuple[QuestionAccuracy, ...]
    per_truth: tuple[TruthAccuracy, ...]


def proportion(correct: int, n: int) -> Proportion:
    """The rate and its 95 % Wilson score interval."""
    if n == 0:
        nan = float("nan")
        return Proportion(0, 0, nan, nan, nan)
    from statsmodels.stats.proportion import proportion_confint

    low, high = proportion_confint(correct, n, alpha=0.05, method="wilson")
    return Proportion(n, correct, correct / n, float(low), float(high))


def _of(rows: pd.DataFrame) -> Proportion:
    return proportion(int(rows["correct"].sum()), len(rows))


def accuracy(answers: Answers) -> Accuracy:
    scored = answers.scored
    per_question = tuple(
        QuestionAccuracy(q.question, q.question_type,
                         _of(scored[scored["question"] == q.question]))
        for q in answers.questions.values() if q.question_type != "text"
    )
    per_truth = []
    for question in answers.questions.values():
        rows = scored[scored["question"] == question.question]
        truths = [t for t in question.levels if t in set(rows["truth"])] or sorted(
            set(rows["truth"]))
        for truth in truths:
            per_truth.append(TruthAccuracy(question.question, truth,
                                           _of(rows[rows["truth"] == truth])))
    return Accuracy(_of(scored), per_question, tuple(per_truth))
