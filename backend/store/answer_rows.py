"""Answers as long-format rows: one row per answer, the contract of ``docs/analysis.md``
("The answers CSV"), read by :mod:`analysis.training`.

Each answered trial (status ``rated``; a voided trial's answers, and those of a practice case
felt again with its truth shown, are kept in the store but not exported) gives one row per
question it asks, with the case's truth and whether the answer is right
(:func:`backend.study.questions.is_correct`), the case's preset and paper parameters (empty for
a composed model) and the session's constants. ``session_index`` numbers a participant's
sessions with answers, 1, 2, … in creation order, across the whole database.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Final

from backend.store import answers, records, repository
from backend.store.export import ratings_stem
from backend.store.files import create_unique, write_csv
from backend.study.adaptive.lab import design_from_json
from backend.study.questions import is_correct, truth_label
from backend.study.scoring import AGAIN_REASON, case_of
from backend.study.states import TrialStatus

#: Answers CSV columns, in order: the contract's required ones first.
ANSWER_COLUMNS: Final = (
    "participant",
    "session_id",
    "session_index",
    "mode",
    "case",
    "question",
    "question_type",
    "levels",
    "truth",
    "answer",
    "correct",
    "answer_time",
    "answer_seconds",
    "preset",
    "T_k",
    "T_smax",
    "J",
    "k_r",
    "experiment",
    "experiment_version",
    "seed",
    "set",
    "index_in_set",
    "overall_index",
    "trial_id",
)


def _session_indices(connection: sqlite3.Connection) -> dict[str, int]:
    """Each session with answers → its 1-based number among its participant's."""
    rows = connection.execute(
        """SELECT s.session_id, s.participant FROM sessions s
            WHERE EXISTS (SELECT 1 FROM answers a WHERE a.session_id = s.session_id)
            ORDER BY s.created_at, s.session_id"""
    )
    counts: dict[str, int] = {}
    found: dict[str, int] = {}
    for row in rows:
        counts[row["participant"]] = counts.get(row["participant"], 0) + 1
        found[row["session_id"]] = counts[row["participant"]]
    return found


def answer_rows(
    connection: sqlite3.Connection, session_id: str, indices: Mapping[str, int] | None = None
) -> list[dict[str, object]]:
    """Long-format answer rows of one session, keyed by :data:`ANSWER_COLUMNS`."""
    session = repository.session(connection, session_id)
    design = design_from_json(session.design_json, f"session {session_id}")
    questions = design.spec.questions
    stored = answers.by_trial(connection, session_id)
    index = (indices if indices is not None else _session_indices(connection)).get(session_id)
    rows: list[dict[str, object]] = []
    for record in records.trial_records(connection, session_id):
        trial = record.row
        given = stored.get(trial.trial_id)
        if given is None or trial.status is not TrialStatus.RATED or trial.reason == AGAIN_REASON:
            continue  # not answered, voided, or a case felt again with its truth shown
        case = case_of(design, trial.combination)
        for question in questions:
            answer = given.get(question.id)
            value = None if answer is None else answer.value
            truth = None if case is None else case.truth.get(question.id)
            correct = is_correct(question, truth, value)
            rows.append({
                "participant": session.participant,
                "session_id": session_id,
                "session_index": index,
                "mode": design.spec.session_mode,
                "case": None if case is None else case.id,
                "question": question.id,
                "question_type": question.type,
                "levels": "|".join(question.levels) or None,
                "truth": truth_label(truth) or None,
                "answer": truth_label(value) or None,
                "correct": None if correct is None else int(correct),
                "answer_time": None if answer is None else answer.recorded_at,
                "answer_seconds": None if answer is None else answer.answer_seconds,
                "preset": None if case is None else case.preset,
                **{s: record.params.get(s) for s in ("T_k", "T_smax", "J", "k_r")},
                "experiment": session.experiment,
                "experiment_version": session.experiment_version,
                "seed": session.seed,
                "set": trial.set_number,
                "index_in_set": record.index_in_set,
                "overall_index": record.overall_index,
                "trial_id": trial.trial_id,
            })
    return rows


def all_answer_rows(connection: sqlite3.Connection) -> list[dict[str, object]]:
    """Answer rows of every session, sessions in creation order."""
    indices = _session_indices(connection)
    rows: list[dict[str, object]] = []
    for session_id in indices:
        rows.extend(answer_rows(connection, session_id, indices))
    return rows


def export_answers(
    connection: sqlite3.Connection, session_id: str, out_dir: Path
) -> Path | None:
    """Write ``<participant>_<experiment>_<date>_answers.csv``; None for a session whose
    experiment asks no questions (its ratings CSV is the export)."""
    session = repository.session(connection, session_id)
    design = design_from_json(session.design_json, f"session {session_id}")
    if not design.spec.questions:
        return None
    rows = answer_rows(connection, session_id)
    stem = ratings_stem(session.participant, session.experiment, session.created_at) + "_answers"
    return create_unique(out_dir, stem, ".csv", lambda h: write_csv(h, ANSWER_COLUMNS, rows))
