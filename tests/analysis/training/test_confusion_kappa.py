"""Confusion matrices and weighted kappa against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.training.answers import Answers, validate_answers
from analysis.training.confusion import confusion, confusions
from analysis.training.kappa import weighted_kappa, weighted_kappas
from analysis.training.synthetic import Generated, TrainingStudy, generate_answers


def _crosstab(frame: pd.DataFrame, question: str, levels: tuple[str, ...]) -> np.ndarray:
    rows = frame[(frame["question"] == question) & (frame["truth"] != "")
                 & (frame["answer"] != "")]
    table = pd.crosstab(rows["truth"], rows["answer"]).reindex(
        index=list(levels), columns=list(levels), fill_value=0)
    return table.to_numpy()


def test_confusion_equals_a_crosstab(answers: Answers, generated: Generated) -> None:
    matrices = {c.question: c for c in confusions(answers)}
    assert set(matrices) == {"symptom", "mas"}
    for question, matrix in matrices.items():
        expected = _crosstab(generated.frame, question, matrix.levels)
        assert (matrix.counts == expected).all()
        drawn = generated.is_correct[(generated.frame["question"] == question).to_numpy()]
        assert int(np.trace(matrix.counts)) == int(np.nansum(drawn))
        assert matrix.n == len(drawn)


def test_unused_levels_are_kept_as_zero_rows_and_columns() -> None:
    frame = generate_answers(TrainingStudy(n_trainees=2, n_sessions=1, n_cases=2)).frame
    answers = validate_answers(frame, "two cases")
    matrix = confusion(answers, "symptom")
    assert matrix.levels == tuple(frame["levels"].iloc[0].split("|"))
    assert matrix.counts.shape == (6, 6)
    assert (matrix.counts[2:, :] == 0).all()  # only the first two symptoms are truths


def test_unanswered_are_counted_apart(answers: Answers) -> None:
    frame = answers.frame.copy()
    frame.loc[frame.index[frame["question"] == "mas"][:3], ["answer", "correct"]] = ["", 0]
    blanked = validate_answers(frame.drop(columns=["session_index"]), "blanked")
    matrix = confusion(blanked, "mas")
    assert matrix.unanswered == 3
    assert matrix.n == confusion(answers, "mas").n - 3


def _pairwise_kappa(x: np.ndarray, y: np.ndarray, power: int) -> float:
    """Weighted kappa from the answers themselves, no table: 1 − mean observed disagreement /
    mean disagreement over all truth × answer pairings, disagreement |i − j|^power."""
    observed = np.mean(np.abs(x - y) ** power)
    chance = np.mean(np.abs(x[:, None] - y[None, :]) ** power)
    return float(1.0 - observed / chance)


def _grade_codes(answers: Answers, question: str) -> tuple[np.ndarray, np.ndarray]:
    levels = answers.questions[question].levels
    rows = answers.frame[(answers.frame["question"] == question)
                         & (answers.frame["truth"] != "") & (answers.frame["answer"] != "")]
    return (np.array([levels.index(t) for t in rows["truth"]], dtype=np.float64),
            np.array([levels.index(a) for a in rows["answer"]], dtype=np.float64))


def test_kappa_matches_an_independent_implementation(answers: Answers) -> None:
    (kappa,) = weighted_kappas(answers)
    truth, answer = _grade_codes(answers, "mas")
    assert kappa.n == len(truth)
    assert kappa.linear == pytest.approx(_pairwise_kappa(truth, answer, 1), abs=1e-9)
    assert kappa.quadratic == pytest.approx(_pairwise_kappa(truth, answer, 2), abs=1e-9)
    # quadratic kappa is also 2·cov / (var x + var y + (mean x − mean y)²), population moments
    cov = np.mean((truth - truth.mean()) * (answer - answer.mean()))
    moment = 2 * cov / (truth.var() + answer.var() + (truth.mean() - answer.mean()) ** 2)
    assert kappa.quadratic == pytest.approx(moment, abs=1e-9)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_kappa_on_other_classes(seed: int) -> None:
    generated = generate_answers(TrainingStudy(n_trainees=3, n_sessions=2, p_first=0.3,
                                               seed=seed))
    answers = validate_answers(generated.frame, "class")
    truth, answer = _grade_codes(answers, "mas")
    kappa = weighted_kappa(answers, "mas")
    assert kappa.linear == pytest.approx(_pairwise_kappa(truth, answer, 1), abs=1e-9)
    assert kappa.quadratic == pytest.approx(_pairwise_kappa(truth, answer, 2), abs=1e-9)


def _one_question(pairs: list[tuple[str, str]]) -> Answers:
    rows = [{"participant": "T1", "session_id": "S1", "mode": "exam", "case": f"c{i}",
             "question": "mas", "question_type": "ordinal_grade", "truth": t, "answer": a,
             "correct": int(t == a), "answer_time": f"2026-12-13T10:{i:02d}:00Z",
             "levels": "0|1|1+|2|3|4"} for i, (t, a) in enumerate(pairs)]
    return validate_answers(pd.DataFrame(rows), "hand-made")


def test_known_kappas() -> None:
    perfect = weighted_kappa(_one_question([("0", "0"), ("2", "2"), ("4", "4")]), "mas")
    assert (perfect.linear, perfect.quadratic) == pytest.approx((1.0, 1.0))
    # truths 0 and 4 answered the wrong way round: as far from chance as it gets
    swapped = weighted_kappa(_one_question([("0", "4"), ("4", "0")]), "mas")
    assert swapped.linear == pytest.approx(1 - 4 / 2)  # observed 4 steps, chance 2 on average
    assert swapped.quadratic == pytest.approx(1 - 16 / 8)


def test_kappa_undefined_is_a_reason() -> None:
    same = weighted_kappa(_one_question([("2", "2")] * 4), "mas")
    assert same.skipped_reason and "kappa is undefined" in same.skipped_reason
    assert math.isnan(same.linear) and same.n == 4
    single = weighted_kappa(_one_question([("2", "3")]), "mas")
    assert single.skipped_reason == "needs at least two answers with a truth"

