"""Adaptive sessions in the store: the chooser's state, and the trial list that grows.

An adaptive session (:class:`~backend.study.adaptive.lab.AdaptiveDesign`) starts with one planned
trial. Each answer then takes two steps:

1. **The answer commits** (the rating's own transaction, :meth:`SessionService.submit_rating`):
   the rating, the trial's status and the chooser state rebuilt from the session's rated trials
   (:func:`refresh`, table ``adaptive_state``) are written together. The session stays ``ready``
   while the chooser has budget left (:func:`more_planned`), else it completes.
2. **The next trial is chosen** (:meth:`SessionService.plan_next`, after that commit): the
   state is read back, the pure chooser (:func:`backend.study.adaptive.optimize.next_trial`)
   runs *outside* the service lock, and the trial is appended in a second transaction, which
   first checks that nothing changed meanwhile. When the stopping rule holds, the session
   completes instead.

The chooser is a pure function of the persisted state (design, seed, answers in order), so a
process killed at any point, between the two steps too, plans exactly the same trial when it
restarts (:meth:`SessionService.__init__` runs ``plan_next`` for every open adaptive
session).

The chooser's history is the session's rated trials in the order their ratings were committed;
a voided rating leaves it (and the budget then allows one more trial). An interrupted trial has
no answer: it is presented again next, with the same stimulus (``interrupted = "repeat"``).

**Group mode** (``mode = "group"``, :attr:`AdaptiveDesign.pooled`): the sessions of one design
(experiment name and version, each stored in group mode) share one surrogate. A session's state
then holds the *pool*: every rated trial of those sessions, in the order the ratings committed
(``rating_id``), each answer tagged with its session's participant code (the surrogate's
per-participant offset) and its session, plus ``pool`` (the session's participant, its own
answers, the pool's sessions and participants, and the last rating it holds). The snapshot is
taken in the transaction of the session's *own* answer (or void): an answer of another session
enters at this session's next answer, never between its answer and its next trial, so the next
trial is a pure function of what that transaction persisted and a crash changes nothing. The
budget and the stopping rule count the session's own answers
(:mod:`backend.study.adaptive.group`); a voided rating leaves the pool at the next snapshot of
each session.

SQL here takes the caller's connection and never commits (see :mod:`backend.store.repository`).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from backend.store import repository, threshold
from backend.store.repository import SessionRow, TrialRow
from backend.study.adaptive.lab import AdaptiveDesign
from backend.study.adaptive.lab_threshold import ThresholdDesign
from backend.study.design import ExperimentDesign
from backend.study.states import SessionState, TrialStatus

if TYPE_CHECKING:
    from backend.store.acting import Act


@dataclass(frozen=True, slots=True)
class ChooserRow:
    """One row of ``adaptive_state``.

    Attributes:
        answers: the answers in the state (its history's length).
        state: the chooser's ``to_dict()`` (``kind``, ``design``, ``history``).
        stop_reason: why the stopping rule ended the session; None while it runs.
    """

    session_id: str
    kind: str
    answers: int
    state: dict[str, Any]
    stop_reason: str | None
    updated_at: str


@dataclass(frozen=True, slots=True)
class Choice:
    """What the chooser decided from a state of ``answers`` answers: a stimulus, or a stop."""

    answers: int
    stimulus: dict[str, float] | None
    stop_reason: str | None = None
    #: the persisted state it was chosen from (applied only if that is still the state)
    based_on: Mapping[str, Any] | None = None


# ------------------------------------------------------------------------------- SQL


def read(connection: sqlite3.Connection, session_id: str) -> ChooserRow | None:
    row = connection.execute(
        "SELECT * FROM adaptive_state WHERE session_id = ?", (session_id,)
    ).fetchone()
    if row is None:
        return None
    return ChooserRow(
        session_id=row["session_id"],
        kind=row["kind"],
        answers=int(row["answers"]),
        state=json.loads(row["state_json"]),
        stop_reason=row["stop_reason"],
        updated_at=row["updated_at"],
    )


def write(
    connection: sqlite3.Connection,
    session_id: str,
    state: Mapping[str, Any],
    now: str,
    stop_reason: str | None = None,
) -> None:
    """Insert or replace the session's chooser state."""
    connection.execute(
        "INSERT INTO adaptive_state (session_id, kind, answers, state_json, stop_reason,"
        " updated_at) VALUES (?, ?, ?, ?, ?, ?)"
        " ON CONFLICT (session_id) DO UPDATE SET answers = excluded.answers,"
        " state_json = excluded.state_json, stop_reason = excluded.stop_reason,"
        " updated_at = excluded.updated_at",
        (
            session_id,
            state["kind"],
            len(state["history"]),
            json.dumps(state),  # not sort_keys: the order of the parameters is the box's axes
            stop_reason,
            now,
        ),
    )


def pool_rows(
    connection: sqlite3.Connection, session: SessionRow
) -> list[tuple[int, str, str, str, float]]:
    """(rating_id, session_id, participant, params_json, rating) of every rated trial of the
    group-mode sessions of ``session``'s design (name and version), in commit order."""
    rows = connection.execute(
        "SELECT r.rating_id, s.session_id, s.participant, t.params_json, r.value"
        " FROM ratings r JOIN trials t ON t.trial_id = r.trial_id"
        " JOIN sessions s ON s.session_id = r.session_id"
        " WHERE s.experiment = ? AND s.experiment_version = ? AND t.status = ?"
        " AND json_extract(s.design_json, '$.mode') = 'group' ORDER BY r.rating_id",
        (session.experiment, session.experiment_version, TrialStatus.RATED),
    ).fetchall()
    return [(int(r[0]), str(r[1]), str(r[2]), str(r[3]), float(r[4])) for r in rows]


def _next_seq(connection: sqlite3.Connection, session_id: str) -> float:
    last = connection.execute(
        "SELECT MAX(seq) FROM trials WHERE session_id = ?", (session_id,)
    ).fetchone()[0]
    return (float(last) if last is not None else repository.SET_STRIDE) + 1.0


# ------------------------------------------------------------------------------- the session


def is_adaptive(design: ExperimentDesign) -> bool:
    """An optimize or a threshold session (:mod:`backend.store.threshold`)."""
    return isinstance(design, (AdaptiveDesign, ThresholdDesign))


def state_of(
    connection: sqlite3.Connection, session: SessionRow, design: AdaptiveDesign
) -> dict[str, Any]:
    """The chooser state (``OptimizeState.to_dict()`` format) of the session's rated trials,
    each answer with the session's participant code. Built here without importing the chooser
    (scikit-learn takes seconds to import), as it runs inside the rating's transaction.

    In group mode, the pool (see the module docstring)."""
    if design.pooled:
        return _pooled_state(connection, session, design)
    return {
        "kind": "optimize",
        "design": design.adaptive.model_dump(mode="json"),
        "history": [
            {"stimulus": design.stimulus_of(json.loads(params)), "rating": rating,
             "participant": session.participant}
            for _, params, rating in repository.rated_in_commit_order(
                connection, session.session_id
            )
        ],
    }  # fmt: skip


def _pooled_state(
    connection: sqlite3.Connection, session: SessionRow, design: AdaptiveDesign
) -> dict[str, Any]:
    rows = pool_rows(connection, session)
    return {
        "kind": "optimize",
        "design": design.adaptive.model_dump(mode="json"),
        "history": [
            {"stimulus": design.stimulus_of(json.loads(params)), "rating": rating,
             "participant": participant, "session": session_id}
            for _, session_id, participant, params, rating in rows
        ],
        "pool": {
            "participant": session.participant,
            "own": sum(1 for row in rows if row[1] == session.session_id),
            "sessions": len({row[1] for row in rows}),
            "participants": len({row[2] for row in rows}),
            "through_rating": rows[-1][0] if rows else None,
        },
    }  # fmt: skip


def own_answers(row: ChooserRow) -> int:
    """The session's own answers in its state (the whole history unless pooled)."""
    pool = row.state.get("pool")
    return row.answers if pool is None else int(pool["own"])


def own_state(state: Mapping[str, Any], session_id: str) -> dict[str, Any]:
    """A state with the session's own answers only (a pooled one without the others')."""
    if "pool" not in state:
        return dict(state)
    history = [
        {k: item[k] for k in ("stimulus", "rating", "participant")}
        for item in state["history"]
        if item["session"] == session_id
    ]
    return {"kind": state["kind"], "design": state["design"], "history": history}


def first_trial(session_id: str, design: AdaptiveDesign) -> TrialRow:
    """The first trial of a new adaptive session (pending), chosen from the empty state."""
    from backend.study.adaptive import optimize

    stimulus = optimize.next_trial(optimize.start(design.adaptive))
    return _trial_row(session_id, repository.SET_STRIDE + 1.0, 0, design, stimulus)


def start_state(design: AdaptiveDesign) -> dict[str, Any]:
    """The persisted state of a new session: the design, no answers."""
    return {"kind": "optimize", "design": design.adaptive.model_dump(mode="json"), "history": []}


def _trial_row(
    session_id: str, seq: float, answers: int, design: AdaptiveDesign, stimulus: dict[str, float]
) -> TrialRow:
    return TrialRow(
        trial_id=repository.new_trial_id(),
        session_id=session_id,
        seq=seq,
        set_number=1,
        combination=answers,  # the chooser step that chose it: the session's answers before it
        params_json=repository.params_json(design.params_of(stimulus)),
        status=TrialStatus.PENDING,
    )


def refresh(act: Act) -> int:
    """Rebuild and persist the chooser state from the rated trials, in ``act``'s transaction;
    returns the number of answers."""
    design = act.design
    if isinstance(design, ThresholdDesign):
        state = threshold.state_of(act.connection, act.session, design)
    else:
        assert isinstance(design, AdaptiveDesign)
        state = state_of(act.connection, act.session, design)
    write(act.connection, act.session.session_id, state, act.now())
    return len(state["history"])


def more_planned(connection: sqlite3.Connection, session_id: str) -> Callable[[int], bool]:
    """For :attr:`Act.more_planned`: whether the chooser will plan another trial once the
    action acting now has added (+1) or removed (−1) an answer."""

    def more(change: int) -> bool:
        row = read(connection, session_id)
        if row is None or row.stop_reason is not None:
            return False
        budget = int(row.state["design"]["budget"])
        return len(repository.rated_in_commit_order(connection, session_id)) + change < budget

    return more


def needs_plan(connection: sqlite3.Connection, session: SessionRow) -> ChooserRow | None:
    """The chooser row when the session waits for its next trial to be chosen, else None."""
    if session.state is SessionState.COMPLETED:
        return None
    row = read(connection, session.session_id)
    if row is None or row.stop_reason is not None:
        return None
    if repository.first_pending(connection, session.session_id) is not None:
        return None
    if repository.open_trial(connection, session.session_id) is not None:
        return None
    if own_answers(row) >= int(row.state["design"]["budget"]):
        return None
    return row


def choose(row: ChooserRow, participant: str) -> Choice | threshold.ThresholdChoice:
    """The chooser's decision from a stored state: pure, slow (the GP); no lock needed."""
    from backend.study.adaptive import group, optimize

    if row.kind == "threshold":
        return threshold.choose(row)

    state = optimize.OptimizeState.from_dict(row.state)
    own = own_answers(row)
    if group.finished(state, own):
        best = optimize.recommend(state)
        pooled = "" if own == row.answers else f" of its own ({row.answers} in the group's pool)"
        reason = (
            f"stopping rule: P(incumbent within {state.spec.optimize.stop_tolerance:g} of the "
            f"best) = {best.probability_best:.3f} > {state.spec.optimize.stop_probability:g} "
            f"after {own} answers{pooled}"
        )
        return Choice(row.answers, None, reason, row.state)
    return Choice(row.answers, group.next_trial(state, own, participant), None, row.state)


def apply(act: Act, choice: Choice | threshold.ThresholdChoice) -> str | None:
    """Append the chosen trial (or complete the session), if the session still waits for
    exactly this choice; returns the new trial's id (None if stopped or already planned)."""
    design = act.design
    session = act.session
    row = needs_plan(act.connection, session)
    based_on = choice.based_on if isinstance(choice, Choice) else None  # a pooled state
    if row is None or row.answers != choice.answers or (
        based_on is not None and row.state != based_on
    ):
        return None  # planned meanwhile (another caller), or the answers changed: plan again
    if isinstance(choice, threshold.ThresholdChoice):
        return threshold.apply(act, choice, row, _next_seq(act.connection, session.session_id))
    assert isinstance(design, AdaptiveDesign)
    if choice.stimulus is None:
        write(act.connection, session.session_id, row.state, act.now(), choice.stop_reason)
        paused = session.state is SessionState.PAUSED
        state = SessionState.PAUSED if paused else SessionState.COMPLETED
        act.set_state(state, SessionState.COMPLETED if paused else None)
        act.audit(
            "adaptive_stop",
            {"state": session.state},
            {"state": SessionState.COMPLETED, "answers": choice.answers},
            detail=choice.stop_reason,
        )
        return None
    trial = _trial_row(
        session.session_id,
        _next_seq(act.connection, session.session_id),
        own_answers(row),  # the session's own answers (pooled: not the pool's)
        design,
        choice.stimulus,
    )
    repository.insert_trials(act.connection, [trial])
    act.audit(
        "plan_trial", {}, {"answers": choice.answers, "trial": trial.trial_id},
        trial_id=trial.trial_id,
    )  # fmt: skip
    return trial.trial_id


def sessions_to_plan(connection: sqlite3.Connection) -> list[str]:
    """Adaptive sessions that are not completed (to plan for at start-up)."""
    return [
        str(row[0])
        for row in connection.execute(
            "SELECT a.session_id FROM adaptive_state a JOIN sessions s"
            " ON s.session_id = a.session_id WHERE s.state != ? AND a.stop_reason IS NULL",
            (SessionState.COMPLETED,),
        )
    ]


def all_states(connection: sqlite3.Connection) -> list[tuple[str, str, str, dict[str, Any]]]:
    """(session_id, participant, experiment, chooser state) of every adaptive session, in
    creation order; a pooled state with the session's own answers only (each answer once)."""
    rows = connection.execute(
        "SELECT a.session_id, s.participant, s.experiment, a.state_json FROM adaptive_state a"
        " JOIN sessions s ON s.session_id = a.session_id ORDER BY s.created_at, s.session_id"
    ).fetchall()
    return [
        (str(r[0]), str(r[1]), str(r[2]), own_state(json.loads(r[3]), str(r[0]))) for r in rows
    ]
