"""Generated classes (analysis.training.synthetic) for the training-statistics tests."""

from __future__ import annotations

import pytest

from analysis.training.answers import Answers, validate_answers
from analysis.training.synthetic import Generated, TrainingStudy, generate_answers

MINIMAL_HEADER = ("participant,session_id,mode,case,question,question_type,truth,answer,"
                  "correct,answer_time,levels")


@pytest.fixture(scope="session")
def generated() -> Generated:
    """Six trainees × four sessions × ten cases, four grading clinicians, free notes."""
    return generate_answers(TrainingStudy(n_graders=4, with_notes=True))


@pytest.fixture
def answers(generated: Generated) -> Answers:
    return validate_answers(generated.frame.copy(), source="generated.csv")
