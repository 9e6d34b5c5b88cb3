"""Blinding is structural: the participant's models cannot carry parameters."""

from __future__ import annotations

from backend.api.models import (
    AnchorOut,
    PairingResult,
    ParticipantState,
    RatingAck,
    ScaleOut,
    TrialOut,
    TwoIntervalOut,
)
from backend.api.training_models import AnswersAck, ParticipantTraining, QuestionOut


def test_participant_models_have_no_parameter_fields_and_forbid_extras() -> None:
    assert set(ParticipantState.model_fields) == {
        "session_id", "phase", "trial_id", "trial_number", "total_trials", "seconds_left",
        "saved_rating", "scale", "training", "two_interval",
    }  # fmt: skip
    # Threshold sessions: only the timing and the question, never the stimuli or the order.
    assert set(TwoIntervalOut.model_fields) == {
        "interval_seconds", "pause_seconds", "question", "first_value", "second_value",
    }  # fmt: skip
    assert TwoIntervalOut.model_config.get("extra") == "forbid"
    # Training mode's part: questions, and the truth only where the mode allows (issue 13).
    assert set(ParticipantTraining.model_fields) == {
        "mode", "questions", "answered_trial_id", "feedback", "feedback_trial_number", "score",
        "can_feel_again", "again_truth",
    }  # fmt: skip
    assert not {"params", "preset", "case", "model"} & set(QuestionOut.model_fields)
    # The scale is the experiment's rating scale, nothing about the trial.
    assert set(ScaleOut.model_fields) == {"min", "max", "step", "decimals", "anchors"}
    assert set(AnchorOut.model_fields) == {"value", "text"}
    assert set(RatingAck.model_fields) == {"trial_id", "value", "saved", "duplicate"}
    assert set(PairingResult.model_fields) == {"token", "session_id", "expires_at"}
    for model in (
        ParticipantState, RatingAck, PairingResult, ScaleOut, AnchorOut, ParticipantTraining,
        QuestionOut, AnswersAck,
    ):  # fmt: skip
        assert model.model_config.get("extra") == "forbid"
    # Parameters live only on the experimenter's trial model.
    assert "params" in TrialOut.model_fields
