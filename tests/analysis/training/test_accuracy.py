"""Accuracy with Wilson intervals (analysis.training.accuracy) on generated answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from analysis.training.accuracy import accuracy, proportion
from analysis.training.answers import Answers
from analysis.training.synthetic import Generated


def _wilson(correct: int, n: int) -> tuple[float, float]:
    """Closed form (Wilson 1927): (p + z²/2n ± z√(p(1−p)/n + z²/4n²)) / (1 + z²/n)."""
    z = stats.norm.ppf(0.975)
    p = correct / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)


@pytest.mark.parametrize(("correct", "n"), [(0, 1), (1, 1), (7, 10), (0, 25), (389, 560)])
def test_wilson_matches_the_closed_form(correct: int, n: int) -> None:
    value = proportion(correct, n)
    assert (value.ci95_low, value.ci95_high) == pytest.approx(_wilson(correct, n), abs=1e-12)
    assert value.rate == correct / n
    assert 0.0 <= value.ci95_low <= value.rate <= value.ci95_high <= 1.0


def test_no_scored_answers_give_nan_not_an_error() -> None:
    value = proportion(0, 0)
    assert value.n == 0 and math.isnan(value.rate) and math.isnan(value.ci95_low)


def test_counts_are_exactly_the_drawn_ones(answers: Answers, generated: Generated) -> None:
    drawn = generated.frame.assign(drawn=generated.is_correct)
    scored = drawn[~np.isnan(generated.is_correct)]
    result = accuracy(answers)
    assert result.overall.n == len(scored)
    assert result.overall.correct == int(scored["drawn"].sum())
    by_question = {q.question: q.proportion for q in result.per_question}
    assert set(by_question) == {"symptom", "mas"}  # the text note is not scored
    for question, rows in scored.groupby("question"):
        assert (by_question[str(question)].n, by_question[str(question)].correct) == (
            len(rows), int(rows["drawn"].sum()))
    per_truth = {(t.question, t.truth): t.proportion for t in result.per_truth}
    expected = scored.groupby(["question", "truth"])["drawn"].agg(["size", "sum"])
    assert len(per_truth) == len(expected)
    for (question, truth), row in expected.iterrows():
        got = per_truth[(question, truth)]
        assert (got.n, got.correct) == (row["size"], row["sum"])
        assert (got.ci95_low, got.ci95_high) == pytest.approx(_wilson(got.correct, got.n))


def test_per_truth_follows_the_declared_order(answers: Answers) -> None:
    truths = [t.truth for t in accuracy(answers).per_truth if t.question == "mas"]
    levels = answers.questions["mas"].levels
    assert truths == [level for level in levels if level in truths]
