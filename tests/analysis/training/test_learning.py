"""Learning curves and the logistic mixed model (analysis.training.learning)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.training.answers import Answers, validate_answers
from analysis.training.learning import learning, learning_model
from analysis.training.synthetic import Generated, TrainingStudy, generate_answers


def test_curve_is_the_drawn_accuracy_per_trainee_and_session(
    answers: Answers, generated: Generated
) -> None:
    frame = generated.frame.assign(drawn=generated.is_correct)
    trainees = frame[frame["mode"].isin(["practice", "exam"]) & frame["drawn"].notna()]
    expected = trainees.groupby(["participant", "session_index"])["drawn"].agg(["size", "sum"])
    curve = learning(answers).curve
    assert len(curve) == len(expected) == 6 * 4
    for point in curve:
        row = expected.loc[(point.participant, point.session_index)]
        assert (point.n, point.correct) == (row["size"], row["sum"])
        assert point.rate == row["sum"] / row["size"]
    assert not any(p.participant.startswith("C") for p in curve)  # graders are not trainees


def test_model_recovers_the_planted_gain() -> None:
    study = TrainingStudy(n_trainees=30, n_sessions=6, gain=0.4, trainee_sd=0.5, seed=7)
    model = learning(validate_answers(generate_answers(study).frame, "class")).model
    assert model.skipped_reason is None
    assert model.n_obs == 30 * 6 * 10 * 2 and model.n_trainees == 30 and model.n_sessions == 6
    assert abs(model.slope_per_session - study.gain) < 4 * model.slope_sd
    assert model.slope_sd < 0.05
    assert model.odds_ratio_per_session == pytest.approx(math.exp(model.slope_per_session))
    assert model.p_slope_positive > 0.999
    first = np.log(study.p_first / (1 - study.p_first))
    assert abs(model.intercept - first) < 4 * model.intercept_sd + 0.1
    assert 0.2 < model.trainee_sd < 1.0


def test_no_gain_gives_a_slope_near_zero() -> None:
    study = TrainingStudy(n_trainees=20, n_sessions=5, gain=0.0, seed=3)
    model = learning(validate_answers(generate_answers(study).frame, "flat")).model
    assert abs(model.slope_per_session) < 4 * model.slope_sd


def _rows(correct: list[int], trainees: list[str], sessions: list[int]) -> pd.DataFrame:
    return pd.DataFrame({"participant": trainees, "session_index": sessions,
                         "correct": np.asarray(correct, dtype=np.float64)})


@pytest.mark.parametrize(
    ("rows", "reason"),
    [
        (_rows([], [], []), "no scored practice or exam answers"),
        (_rows([1, 1, 1, 1], ["a", "a", "b", "b"], [1, 2, 1, 2]),
         "every scored answer is correct"),
        (_rows([0, 0, 0], ["a", "b", "b"], [1, 1, 2]), "every scored answer is wrong"),
        (_rows([0, 1, 1, 0], ["a", "a", "b", "b"], [1, 1, 1, 1]), "at least two session"),
        (_rows([0, 1, 1, 0], ["a", "a", "a", "a"], [1, 2, 1, 2]), "at least two trainees"),
    ],
)
def test_unfittable_model_states_its_reason(rows: pd.DataFrame, reason: str) -> None:
    model = learning_model(rows)
    assert model.skipped_reason is not None and reason in model.skipped_reason
    assert math.isnan(model.slope_per_session)
