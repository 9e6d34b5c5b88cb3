"""Threshold sessions in the store: two-interval trials and their QUEST+ state.

A threshold session (:class:`~backend.study.adaptive.lab_threshold.ThresholdDesign`) runs as an
optimize session does (:mod:`backend.store.adaptive`: the answer and the chooser state commit
together; the next trial is chosen after that commit, outside the service lock, and appended
only if the answers did not change meanwhile), with two differences:

- each trial has two stimuli. Table ``trial_intervals`` keeps both full models, which
  interval held the comparison, Δ and the segment lengths, written in the same transaction as
  the trial. ``trials.params_json`` holds the comparison (the stimulus under test; the reference
  is the design's). A trial repeated after an interruption presents its original's stimuli
  in the same order (:func:`intervals_of` follows ``repeat_of``);
- the answer is the rating on the shell scale: 1 = first interval, 2 = second
  (:func:`~backend.study.adaptive.lab_threshold.chosen_of`); the QUEST+ history is built from
  the rated trials and their intervals, in the order the answers committed.

The chooser (:func:`backend.study.adaptive.threshold.next_trial`) is a pure function of the
persisted state (design, seed, answers in order), and the trial's order is drawn from a
generator seeded by (seed, answers), so a restart after ``kill -9`` plans the same trial.

SQL here takes the caller's connection and never commits (see :mod:`backend.store.repository`).
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from backend.store import repository
from backend.store.repository import SessionRow, TrialRow
from backend.study.adaptive.lab_threshold import ThresholdDesign, chosen_of
from backend.study.states import SessionState, TrialStatus

if TYPE_CHECKING:
    from backend.store.acting import Act
    from backend.store.adaptive import ChooserRow
    from backend.study.adaptive.threshold import TwoIntervalTrial


@dataclass(frozen=True, slots=True)
class Intervals:
    """A two-interval trial's stimuli (one row of ``trial_intervals``).

    Attributes:
        trial_id: the trial that holds the row (for a repeat: the original).
        first / second: each interval's full model (paper symbol → value).
        comparison_first: the comparison was the first interval.
        difference: Δ = comparison − reference, in the parameter's unit.
        interval_seconds / pause_seconds: the segment lengths [s] (the design's).
    """

    trial_id: str
    first: dict[str, float]
    second: dict[str, float]
    comparison_first: bool
    difference: float
    interval_seconds: float
    pause_seconds: float


@dataclass(frozen=True, slots=True)
class ThresholdChoice:
    """What the chooser decided from a state of ``answers`` answers: a trial, or a stop."""

    answers: int
    trial: TwoIntervalTrial | None
    stop_reason: str | None = None


# ------------------------------------------------------------------------------- SQL


def insert(
    connection: sqlite3.Connection,
    session_id: str,
    trial_id: str,
    trial: TwoIntervalTrial,
    interval_seconds: float,
) -> None:
    """Store the stimuli of a new two-interval trial (in the trial's transaction)."""
    connection.execute(
        "INSERT INTO trial_intervals (trial_id, session_id, first_json, second_json,"
        " comparison_first, difference, interval_seconds, pause_seconds)"
        " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        (
            trial_id,
            session_id,
            repository.params_json(trial.first),
            repository.params_json(trial.second),
            int(trial.comparison_first),
            trial.difference,
            interval_seconds,
            trial.pause_seconds,
        ),
    )


def _row(row: sqlite3.Row) -> Intervals:
    return Intervals(
        trial_id=str(row["trial_id"]),
        first={k: float(v) for k, v in json.loads(row["first_json"]).items()},
        second={k: float(v) for k, v in json.loads(row["second_json"]).items()},
        comparison_first=bool(row["comparison_first"]),
        difference=float(row["difference"]),
        interval_seconds=float(row["interval_seconds"]),
        pause_seconds=float(row["pause_seconds"]),
    )


def intervals_of(connection: sqlite3.Connection, trial_id: str) -> Intervals | None:
    """The stimuli a trial presents (a repeat: its original's); None for a one-stimulus
    trial."""
    current: str | None = trial_id
    while current is not None:
        row = connection.execute(
            "SELECT * FROM trial_intervals WHERE trial_id = ?", (current,)
        ).fetchone()
        if row is not None:
            return _row(row)
        parent = connection.execute(
            "SELECT repeat_of FROM trials WHERE trial_id = ?", (current,)
        ).fetchone()
        current = None if parent is None else parent[0]
    return None


def session_intervals(connection: sqlite3.Connection, session_id: str) -> dict[str, Intervals]:
    """Every trial of the session with two stimuli (repeats included), by trial id."""
    trial_ids = [
        str(r[0])
        for r in connection.execute(
            "SELECT trial_id FROM trials WHERE session_id = ? ORDER BY seq", (session_id,)
        )
    ]
    out: dict[str, Intervals] = {}
    for trial_id in trial_ids:
        found = intervals_of(connection, trial_id)
        if found is not None:
            out[trial_id] = found
    return out


def answered(connection: sqlite3.Connection, session_id: str) -> list[tuple[Intervals, str]]:
    """(stimuli, chosen interval) of the session's rated trials, in the order the answers
    committed."""
    out: list[tuple[Intervals, str]] = []
    for trial_id, _, value in repository.rated_in_commit_order(connection, session_id):
        found = intervals_of(connection, trial_id)
        if found is not None:
            out.append((found, chosen_of(float(value))))
    return out


# ------------------------------------------------------------------------------- the session


def start_state(design: ThresholdDesign) -> dict[str, Any]:
    """The persisted state of a new session (``ThresholdState.to_dict()``): no answers."""
    return {"kind": "threshold", "design": design.threshold.model_dump(mode="json"), "history": []}


def state_of(
    connection: sqlite3.Connection, session: SessionRow, design: ThresholdDesign
) -> dict[str, Any]:
    """The QUEST+ state (``ThresholdState.to_dict()`` format) of the session's answers."""
    return {
        "kind": "threshold",
        "design": design.threshold.model_dump(mode="json"),
        "history": [
            {"difference": i.difference, "comparison_first": i.comparison_first, "chosen": c}
            for i, c in answered(connection, session.session_id)
        ],
    }


def trial_row(
    session_id: str, seq: float, answers: int, trial: TwoIntervalTrial
) -> TrialRow:
    """A pending trial row of ``trial``; its ``params_json`` is the comparison."""
    comparison = trial.first if trial.comparison_first else trial.second
    return TrialRow(
        trial_id=repository.new_trial_id(),
        session_id=session_id,
        seq=seq,
        set_number=1,
        combination=answers,  # the chooser step that chose it
        params_json=repository.params_json(comparison),
        status=TrialStatus.PENDING,
    )


def first_trial(session_id: str, design: ThresholdDesign) -> tuple[TrialRow, TwoIntervalTrial]:
    """The first trial of a new threshold session (pending), from the empty state."""
    from backend.study.adaptive import threshold

    trial = threshold.next_trial(threshold.start(design.threshold))
    return trial_row(session_id, repository.SET_STRIDE + 1.0, 0, trial), trial


def choose(row: ChooserRow) -> ThresholdChoice:
    """The chooser's decision from a stored state: pure; no lock needed."""
    from backend.study.adaptive import threshold

    state = threshold.ThresholdState.from_dict(row.state)
    if threshold.finished(state):
        return ThresholdChoice(len(state.history), None, f"budget of {state.spec.budget} reached")
    return ThresholdChoice(len(state.history), threshold.next_trial(state))


def apply(act: Act, choice: ThresholdChoice, row: ChooserRow, next_seq: float) -> str | None:
    """Append the chosen trial and its stimuli (or complete the session); ``row`` is the state
    the session waits on, already checked to match ``choice``."""
    design = act.design
    assert isinstance(design, ThresholdDesign)
    session = act.session
    if choice.trial is None:
        from backend.store import adaptive

        adaptive.write(act.connection, session.session_id, row.state, act.now(), choice.stop_reason)
        paused = session.state is SessionState.PAUSED
        act.set_state(
            SessionState.PAUSED if paused else SessionState.COMPLETED,
            SessionState.COMPLETED if paused else None,
        )
        act.audit(
            "adaptive_stop",
            {"state": session.state},
            {"state": SessionState.COMPLETED, "answers": choice.answers},
            detail=choice.stop_reason,
        )
        return None
    trial = trial_row(session.session_id, next_seq, choice.answers, choice.trial)
    repository.insert_trials(act.connection, [trial])
    insert(
        act.connection, session.session_id, trial.trial_id, choice.trial, design.interval_seconds
    )
    act.audit(
        "plan_trial",
        {},
        {
            "answers": choice.answers,
            "trial": trial.trial_id,
            "difference": choice.trial.difference,
            "comparison_first": choice.trial.comparison_first,
        },
        trial_id=trial.trial_id,
    )
    return trial.trial_id


def planned(
    design: ThresholdDesign, session_id: str, seed: int | None
) -> tuple[ThresholdDesign, int, list[TrialRow]]:
    """A new session's design (its seed the design's unless given), seed and first trial."""
    from backend.study.adaptive.lab_threshold import threshold_design

    chosen = design.threshold.seed if seed is None else seed
    spec = design.threshold.model_copy(update={"seed": chosen})
    one = threshold_design(spec, design.source)
    row, _ = first_trial(session_id, one)
    return one, chosen, [row]


def start_session(
    connection: sqlite3.Connection,
    session_id: str,
    design: ThresholdDesign,
    first: TrialRow,
    now: str,
) -> None:
    """In the new session's transaction: its empty QUEST+ state and its first trial's stimuli
    (chosen again from the empty state: the chooser is pure, so these are ``first``'s)."""
    from backend.store import adaptive

    _, trial = first_trial(session_id, design)
    adaptive.write(connection, session_id, start_state(design), now)
    insert(connection, session_id, first.trial_id, trial, design.interval_seconds)
