"""How consistently clinicians grade what the simulator renders (grading studies).

For each question asked in ``grading`` mode, the clinicians are the raters and the cases the
targets. A rater's first answer to a case counts (a repeat is a retest, not a second rater).
Only cases every rater answered enter the table (the count left out is reported):

* Fleiss' kappa (statsmodels ``fleiss_kappa``) on the options chosen, for every question with
  options or a numeric rating (each distinct rating value a category);
* ICC(2,1), absolute agreement of single raters (analysis.reliability, Shrout & Fleiss), for
  ordered answers only: ordinal grades as their position in the scale (0, 1, ...) and ratings
  as numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.reliability import intraclass
from analysis.training.answers import CATEGORICAL_TYPES, Answers, Question

#: Question types graded for consistency.
GRADED_TYPES = (*CATEGORICAL_TYPES, "rating")
#: Question types with an order, for which the ICC is computed.
ORDERED_TYPES = ("ordinal_grade", "rating")


@dataclass(frozen=True)
class Consistency:
    question: str
    question_type: str
    n_cases: int
    n_raters: int
    n_cases_incomplete: int
    fleiss_kappa: float
    icc2_1: float | None
    skipped_reason: str | None = None


def _scores(question: Question, answers: pd.Series) -> np.ndarray:
    if question.levels:
        index = {label: i for i, label in enumerate(question.levels)}
        return answers.map(index).to_numpy(dtype=np.float64)
    values: np.ndarray = pd.to_numeric(answers, errors="coerce").to_numpy(dtype=np.float64)
    return values


def consistency(answers: Answers, question: Question) -> Consistency:
    frame = answers.frame
    rows = frame[(frame["mode"] == "grading") & (frame["question"] == question.question)
                 & (frame["answer"] != "")]
    rows = rows.sort_values("answer_time", kind="stable").drop_duplicates(["case", "participant"])
    scores = pd.Series(_scores(question, rows["answer"]), index=rows.index)
    rows = rows[np.isfinite(scores)]
    table = pd.pivot_table(rows.assign(score=scores[rows.index]), index="case",
                           columns="participant", values="score", aggfunc="first", sort=False)
    complete = table.dropna()
    n_cases, n_raters = complete.shape
    incomplete = len(table) - n_cases
    ordered = question.question_type in ORDERED_TYPES
    nan = float("nan")
    reason = None
    if n_raters < 2:
        reason = "needs at least two clinicians grading the same cases"
    elif n_cases < 2:
        reason = "needs at least two cases that every clinician graded"
    if reason:
        return Consistency(question.question, question.question_type, n_cases, n_raters,
                           incomplete, nan, nan if ordered else None, reason)
    values = complete.to_numpy(dtype=np.float64)
    return Consistency(question.question, question.question_type, n_cases, n_raters, incomplete,
                       _fleiss(values, len(question.levels)),
                       intraclass(values).icc2_1 if ordered else None)


def _fleiss(values: np.ndarray, n_levels: int) -> float:
    from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa

    if n_levels:
        counts, _ = aggregate_raters(values.astype(np.int64), n_cat=n_levels)
    else:
        counts, _ = aggregate_raters(values)
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(fleiss_kappa(counts, method="fleiss"))  # NaN: every grade the same


def consistencies(answers: Answers) -> tuple[Consistency, ...]:
    """One entry per question asked in grading mode (empty without a grading study)."""
    asked = set(answers.frame.loc[answers.frame["mode"] == "grading", "question"])
    return tuple(consistency(answers, q) for q in answers.questions.values()
                 if q.question in asked and q.question_type in GRADED_TYPES)
