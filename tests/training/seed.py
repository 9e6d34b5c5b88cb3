"""A seeded class history for the Trainees page: trainees × sessions of a case set through
SessionService on a real SQLite file, with answers drawn from a fixed plan (each right with a
probability that rises per session), recorded so tests know every count."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from backend.store.service import SessionService
from backend.study.design import load_design
from backend.study.questions import truth_label
from tests.store.helpers import EXPERIMENTS, StepClock


@dataclass(frozen=True)
class Given:
    trainee: str
    session: int
    case: str
    question: str
    truth: str
    answer: str
    right: bool


@dataclass
class Seeded:
    """Every scored answer given (a range as ``lo|hi``; a wrong one is ``[lo, lo]``, farther
    than the tolerance from every shipped truth's ``hi``)."""

    answers: list[Given] = field(default_factory=list)


def seed_class(
    db: Path, experiment: str = "training_crepitus", trainees: int = 3, sessions: int = 4,
    seed: int = 5,
) -> Seeded:
    """Run every session to the end (the last one an exam)."""
    design = load_design(EXPERIMENTS / f"{experiment}.toml")
    rng = np.random.default_rng(seed)
    seeded = Seeded()
    service = SessionService(db, EXPERIMENTS, clock=StepClock())
    try:
        for number in range(1, sessions + 1):
            for t in range(trainees):
                code = f"TR{t + 1:02d}"
                mode = "exam" if number == sessions else "practice"
                sid = service.create_session(
                    experiment, code, "experimenter", 100 * t + number, mode
                ).session_id
                for _ in range(design.trial_count):
                    # Started and ended as run_to_rating does; the started trial names its case
                    # (reading the session again would rebuild every trial's model).
                    trial = service.start_trial(sid, "experimenter")
                    service.end_trial(sid, "experimenter")
                    trial_id = trial.trial_id
                    case = design.spec.cases[trial.combination]
                    answers: dict[str, object] = {}
                    for question in design.spec.questions:
                        truth = case.truth.get(question.id)
                        if truth is None:
                            continue
                        right = rng.random() < 0.3 + 0.15 * number + 0.05 * t
                        if isinstance(truth, list):
                            value = truth if right else [truth[0], truth[0]]
                            answers[question.id] = value
                            seeded.answers.append(Given(
                                code, number, case.id, question.id, truth_label(truth),
                                truth_label(value), right,
                            ))
                            continue
                        wrong = [o for o in question.levels if o != truth]
                        given = truth if right else str(rng.choice(wrong))
                        answers[question.id] = given
                        seeded.answers.append(
                            Given(code, number, case.id, question.id, truth, given, right)
                        )
                    service.submit_answers(sid, trial_id, answers, f"k-{trial_id}", "participant")
    finally:
        service.close()
    return seeded
