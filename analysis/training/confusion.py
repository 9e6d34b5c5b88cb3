"""Confusion matrices of the categorical questions: rows the truth, columns the answer.

Every option of the question appears as a row and a column in its declared order, with zero
counts kept, so matrices of different trainees or classes line up. Answers left empty are
counted apart (``unanswered``); answers without a truth (a grading study) are not included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.training.answers import CATEGORICAL_TYPES, Answers


@dataclass(frozen=True)
class Confusion:
    """``counts[i, j]``: answers ``levels[j]`` given when the truth was ``levels[i]``."""

    question: str
    question_type: str
    levels: tuple[str, ...]
    counts: np.ndarray
    unanswered: int

    @property
    def n(self) -> int:
        return int(self.counts.sum())


def confusion(answers: Answers, question: str) -> Confusion:
    declared = answers.questions[question]
    frame = answers.frame
    rows = frame[(frame["question"] == question) & (frame["truth"] != "")]
    answered = rows[rows["answer"] != ""]
    index = {label: i for i, label in enumerate(declared.levels)}
    counts = np.zeros((len(index), len(index)), dtype=np.int64)
    np.add.at(counts, (answered["truth"].map(index).to_numpy(dtype=np.int64),
                       answered["answer"].map(index).to_numpy(dtype=np.int64)), 1)
    return Confusion(question, declared.question_type, declared.levels, counts,
                     len(rows) - len(answered))


def confusions(answers: Answers) -> tuple[Confusion, ...]:
    """One matrix per choice, ordinal_grade and direction question."""
    return tuple(confusion(answers, q.question) for q in answers.questions.values()
                 if q.question_type in CATEGORICAL_TYPES)
