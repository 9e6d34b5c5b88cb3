"""Clinician consistency: Fleiss' kappa and ICC(2,1) across grading clinicians."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from analysis.training.answers import Answers, validate_answers
from analysis.training.consistency import consistencies


def _fleiss_by_hand(table: np.ndarray, n_categories: int) -> float:
    """Fleiss (1971) from a cases × raters table of category codes."""
    n_cases, raters = table.shape
    counts = np.stack([(table == c).sum(axis=1) for c in range(n_categories)], axis=1)
    agreement = ((counts * (counts - 1)).sum(axis=1) / (raters * (raters - 1))).mean()
    shares = counts.sum(axis=0) / (n_cases * raters)
    chance = float((shares**2).sum())
    return float((agreement - chance) / (1 - chance))


def _icc21_by_anova(table: np.ndarray) -> float:
    """ICC(2,1) from statsmodels' two-way ANOVA of the long table (Shrout & Fleiss 1979)."""
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    n, k = table.shape
    long = pd.DataFrame({"y": table.reshape(-1), "case": np.repeat(np.arange(n), k),
                         "rater": np.tile(np.arange(k), n)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        anova = anova_lm(smf.ols("y ~ C(case) + C(rater)", data=long).fit())
    msr, msc, mse = anova["mean_sq"].to_numpy()[:3]
    return float((msr - mse) / (msr + (k - 1) * mse + k * (msc - mse) / n))


def _grading_table(answers: Answers, question: str) -> np.ndarray:
    levels = answers.questions[question].levels
    rows = answers.frame[(answers.frame["mode"] == "grading")
                         & (answers.frame["question"] == question)]
    wide = rows.pivot(index="case", columns="participant", values="answer")
    return wide.map(levels.index).to_numpy(dtype=np.float64)


def test_fleiss_and_icc_match_independent_computations(answers: Answers) -> None:
    results = {c.question: c for c in consistencies(answers)}
    assert set(results) == {"symptom", "mas"}
    for question, result in results.items():
        table = _grading_table(answers, question)
        assert (result.n_cases, result.n_raters, result.n_cases_incomplete) == (10, 4, 0)
        levels = len(answers.questions[question].levels)
        assert result.fleiss_kappa == pytest.approx(_fleiss_by_hand(table, levels), abs=1e-9)
    assert results["symptom"].icc2_1 is None  # symptoms have no order
    assert results["mas"].icc2_1 == pytest.approx(
        _icc21_by_anova(_grading_table(answers, "mas")), abs=1e-9)


def _grading(rows: list[tuple[str, str, str]], question_type: str = "ordinal_grade") -> Answers:
    frame = pd.DataFrame([
        {"participant": rater, "session_id": f"G-{rater}", "mode": "grading", "case": case,
         "question": "q", "question_type": question_type, "truth": "", "answer": answer,
         "correct": "", "answer_time": f"2026-12-13T10:{i:02d}:00Z",
         "levels": "0|1|2" if question_type == "ordinal_grade" else ""}
        for i, (rater, case, answer) in enumerate(rows)
    ])
    return validate_answers(frame, "grading")


def test_first_answer_counts_and_incomplete_cases_are_left_out() -> None:
    rows = [("A", "c1", "0"), ("B", "c1", "0"), ("A", "c2", "2"), ("B", "c2", "2"),
            ("A", "c1", "2"),  # A's repeat of c1: a retest, not counted
            ("A", "c3", "1")]  # B never graded c3
    (result,) = consistencies(_grading(rows))
    assert (result.n_cases, result.n_raters, result.n_cases_incomplete) == (2, 2, 1)
    assert result.fleiss_kappa == pytest.approx(1.0)
    assert result.icc2_1 == pytest.approx(1.0)


def test_numeric_ratings_get_fleiss_and_icc() -> None:
    rows = [("A", "c1", "1"), ("B", "c1", "1.5"), ("A", "c2", "3"), ("B", "c2", "3"),
            ("A", "c3", "2"), ("B", "c3", "2")]
    (result,) = consistencies(_grading(rows, "rating"))
    table = np.array([[1, 1.5], [3, 3], [2, 2]])
    assert result.icc2_1 == pytest.approx(_icc21_by_anova(table), abs=1e-9)
    codes = np.searchsorted(np.unique(table), table)
    assert result.fleiss_kappa == pytest.approx(_fleiss_by_hand(codes, 4), abs=1e-9)


@pytest.mark.parametrize(
    ("rows", "reason"),
    [
        ([("A", "c1", "0"), ("A", "c2", "1")], "at least two clinicians"),
        ([("A", "c1", "0"), ("B", "c1", "1")], "at least two cases that every clinician"),
    ],
)
def test_too_little_is_a_reason(rows: list[tuple[str, str, str]], reason: str) -> None:
    (result,) = consistencies(_grading(rows))
    assert result.skipped_reason is not None and reason in result.skipped_reason
    assert math.isnan(result.fleiss_kappa)


def test_no_grading_study_gives_no_entries() -> None:
    frame = pd.DataFrame([{"participant": "T1", "session_id": "S1", "mode": "practice",
                           "case": "c1", "question": "q", "question_type": "direction",
                           "truth": "both", "answer": "both", "correct": 1,
                           "answer_time": "2026-12-13T10:00:00Z"}])
    assert consistencies(validate_answers(frame, "practice only")) == ()
