"""Generated training answers with planted accuracy, for tests, demos and the benchmark.

Each trainee does ``n_sessions`` sessions of ``n_cases`` cases; each case asks the symptom
(``choice``), the MAS grade (``ordinal_grade``) and, with ``with_notes``, a free ``text`` note.
A trainee answers correctly with probability expit(logit(p_first) + gain·(session − 1) + u),
u ~ N(0, trainee_sd²); a wrong symptom is any other symptom, a wrong grade one step up or down.
Optional grading clinicians each grade every case once in ``grading`` mode, agreeing with the
truth with probability ``grader_accuracy``. ``Generated.is_correct`` records every draw, so
tests can compare what an analysis finds with what was drawn, without reading the CSV back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import pandas as pd
from scipy.special import expit, logit

SYMPTOMS: Final = ("crepitus", "spasticity", "lead-pipe rigidity", "cogwheel rigidity",
                   "contracture", "normal")
MAS_LEVELS: Final = ("0", "1", "1+", "2", "3", "4")
START: Final = pd.Timestamp("2026-12-01T09:00:00Z")


@dataclass(frozen=True)
class TrainingStudy:
    """How to draw a class.

    Attributes:
        n_trainees, n_sessions, n_cases: the class size; each session shows every case once.
        p_first: probability of a correct answer in the first session for an average trainee.
        gain: change in log-odds of a correct answer per session.
        trainee_sd: SD of the trainees' log-odds offsets.
        n_graders: clinicians grading every case once (``grading`` mode); 0 for none.
        grader_accuracy: probability a clinician's grade equals the truth.
        with_notes: add an unscored ``note`` text question to each case.
        seed: numpy seed; the same seed gives the same table.
    """

    n_trainees: int = 6
    n_sessions: int = 4
    n_cases: int = 10
    p_first: float = 0.55
    gain: float = 0.35
    trainee_sd: float = 0.4
    n_graders: int = 0
    grader_accuracy: float = 0.8
    with_notes: bool = False
    seed: int = 20261213


@dataclass(frozen=True)
class Generated:
    """The answers table and, row for row, whether each drawn answer was correct (NaN: text)."""

    frame: pd.DataFrame
    is_correct: np.ndarray


def _case_truths(n_cases: int) -> tuple[list[str], list[str]]:
    symptoms = [SYMPTOMS[i % len(SYMPTOMS)] for i in range(n_cases)]
    grades = [MAS_LEVELS[(5 * i + 2) % len(MAS_LEVELS)] for i in range(n_cases)]
    return symptoms, grades


def _wrong(rng: np.random.Generator, levels: tuple[str, ...], truth: int, ordinal: bool) -> int:
    if ordinal:
        step = int(rng.choice([-1, 1]))
        other = truth + step
        return other if 0 <= other < len(levels) else truth - step
    others = [i for i in range(len(levels)) if i != truth]
    return int(rng.choice(others))


def generate_answers(study: TrainingStudy | None = None) -> Generated:
    """Draw the answers CSV of a class (docs/analysis.md, "Training")."""
    study = study or TrainingStudy()
    rng = np.random.default_rng(study.seed)
    symptoms, grades = _case_truths(study.n_cases)
    offsets = rng.normal(0.0, study.trainee_sd, study.n_trainees)
    width = len(str(max(study.n_trainees, study.n_graders, 1)))
    rows: list[dict[str, object]] = []
    correct: list[float] = []
    sessions = [(f"T{t + 1:0{width}d}", t, s) for t in range(study.n_trainees)
                for s in range(study.n_sessions)]
    sessions += [(f"C{g + 1:0{width}d}", -1, 0) for g in range(study.n_graders)]
    questions = (("symptom", "choice", SYMPTOMS, symptoms),
                 ("mas", "ordinal_grade", MAS_LEVELS, grades))
    for number, (participant, trainee, session) in enumerate(sessions):
        grading = trainee < 0
        if grading:
            p = np.full(study.n_cases, study.grader_accuracy)
        else:
            p = expit(logit(study.p_first) + study.gain * session + offsets[trainee]) * np.ones(
                study.n_cases)
        for position, case in enumerate(rng.permutation(study.n_cases)):
            time = START + pd.Timedelta(days=number if grading else session,
                                        minutes=5 * position + 600 * (trainee + 1))
            base = {"participant": participant, "session_id": f"{participant}-S{session + 1}",
                    "session_index": session + 1, "mode": "grading" if grading else
                    ("exam" if session == study.n_sessions - 1 else "practice"),
                    "case": f"case{case + 1:02d}",
                    "T_k": 0.1 + 0.05 * (case % 3), "T_smax": 0.5 + 0.15 * (case % 2),
                    "J": 0.01, "k_r": 100.0, "experiment": "training_mixed",
                    "experiment_version": 1, "seed": study.seed}
            for offset, (question, kind, levels, truths) in enumerate(questions):
                truth = levels.index(truths[case])
                right = bool(rng.random() < p[position])
                answer = truth if right else _wrong(rng, levels, truth, kind == "ordinal_grade")
                rows.append({**base, "question": question, "question_type": kind,
                             "levels": "|".join(levels), "truth": levels[truth],
                             "answer": levels[answer], "correct": int(right),
                             "answer_time": (time + pd.Timedelta(seconds=20 * offset + 30))
                             .isoformat()})
                correct.append(float(right))
            if study.with_notes:
                rows.append({**base, "question": "note", "question_type": "text", "levels": "",
                             "truth": "", "answer": "felt a click" if rng.random() < 0.3 else "",
                             "correct": "", "answer_time": (time + pd.Timedelta(seconds=90))
                             .isoformat()})
                correct.append(float("nan"))
    return Generated(pd.DataFrame(rows), np.asarray(correct, dtype=np.float64))
