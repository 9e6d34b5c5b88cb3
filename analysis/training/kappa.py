"""Grade agreement with the truth: Cohen's weighted kappa per ordinal question.

Linear weights penalise a disagreement by its distance in grades, quadratic weights by its
square (then kappa approaches the ICC). Computed with statsmodels ``cohens_kappa`` on the
confusion matrix over all declared grades, so an unused grade still counts as a step.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from analysis.training.answers import Answers
from analysis.training.confusion import confusion


@dataclass(frozen=True)
class WeightedKappa:
    question: str
    levels: tuple[str, ...]
    n: int
    linear: float
    quadratic: float
    skipped_reason: str | None = None


def weighted_kappa_of(table: np.ndarray, weighting: str) -> float:
    """Weighted kappa of a square truth × answer count table (``linear`` or ``quadratic``)."""
    from statsmodels.stats.inter_rater import cohens_kappa

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(cohens_kappa(table, wt=weighting, return_results=False))


def weighted_kappa(answers: Answers, question: str) -> WeightedKappa:
    matrix = confusion(answers, question)
    table = matrix.counts.astype(np.float64)
    nan = float("nan")
    if matrix.n < 2:
        return WeightedKappa(question, matrix.levels, matrix.n, nan, nan,
                             "needs at least two answers with a truth")
    rows, cols = table.sum(axis=1), table.sum(axis=0)
    if np.count_nonzero(rows) == 1 and np.array_equal(np.flatnonzero(rows), np.flatnonzero(cols)):
        return WeightedKappa(question, matrix.levels, matrix.n, nan, nan,
                             "every truth and every answer is the same grade, so the "
                             "agreement expected by chance is total and kappa is undefined")
    return WeightedKappa(question, matrix.levels, matrix.n,
                         weighted_kappa_of(table, "linear"), weighted_kappa_of(table, "quadratic"))


def weighted_kappas(answers: Answers) -> tuple[WeightedKappa, ...]:
    """One entry per ordinal_grade question."""
    return tuple(weighted_kappa(answers, q.question) for q in answers.questions.values()
                 if q.question_type == "ordinal_grade")
