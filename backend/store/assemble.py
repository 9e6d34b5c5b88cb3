"""Building the frozen views (:mod:`backend.study.views`) from database rows."""

from __future__ import annotations

import json
import sqlite3

from backend.model.params import StickSlipParams
from backend.store.rows import trial_rows
from backend.study.design import ExperimentDesign
from backend.study.states import SessionState, TrialStatus
from backend.study.views import AuditEntry, ExperimentSummary, Note, SessionView, TrialView

_OPEN = {TrialStatus.RUNNING, TrialStatus.AWAITING_RATING}


def _note(row: sqlite3.Row) -> Note:
    return Note(
        note_id=int(row["note_id"]),
        trial_id=row["trial_id"],
        text=row["text"],
        actor=row["actor"],
        at=row["at"],
    )


def _trial(record: dict[str, object], notes: tuple[Note, ...]) -> TrialView:
    params = record["params"]
    assert isinstance(params, dict)
    rating = record["rating"]
    return TrialView(
        trial_id=str(record["trial_id"]),
        session_id=str(record["session_id"]),
        overall_index=int(str(record["overall_index"])),
        set_number=int(str(record["set_number"])),
        index_in_set=int(str(record["index_in_set"])),
        combination=int(str(record["combination"])),
        params=StickSlipParams.from_symbols(params),
        status=TrialStatus(str(record["status"])),
        rating=None if rating is None else float(str(rating)),
        rating_time=None if record["rating_time"] is None else str(record["rating_time"]),
        started_at=None if record["started_at"] is None else str(record["started_at"]),
        ended_at=None if record["ended_at"] is None else str(record["ended_at"]),
        repeat_of=None if record["repeat_of"] is None else str(record["repeat_of"]),
        reason=None if record["reason"] is None else str(record["reason"]),
        has_telemetry=bool(record["has_telemetry"]),
        notes=notes,
    )


def session_view(
    connection: sqlite3.Connection, session: sqlite3.Row, design: ExperimentDesign
) -> SessionView:
    session_id: str = session["session_id"]
    notes = tuple(
        _note(row)
        for row in connection.execute(
            "SELECT * FROM notes WHERE session_id = ? ORDER BY note_id", (session_id,)
        )
    )
    trials = tuple(
        _trial(record, tuple(n for n in notes if n.trial_id == record["trial_id"]))
        for record in trial_rows(connection, session_id)
    )
    current = next((t for t in trials if t.status in _OPEN), None)
    if current is None:
        current = next((t for t in trials if t.status is TrialStatus.PENDING), None)
    protocol = design.spec.protocol
    return SessionView(
        session_id=session_id,
        participant=session["participant"],
        experiment=session["experiment"],
        experiment_version=session["experiment_version"],
        experiment_title=design.spec.title,
        seed=int(session["seed"]),
        state=SessionState(session["state"]),
        paused_from=None
        if session["paused_from"] is None
        else SessionState(session["paused_from"]),
        created_at=session["created_at"],
        updated_at=session["updated_at"],
        current_trial=current,
        rated_count=sum(t.status is TrialStatus.RATED for t in trials),
        remaining_count=sum(t.status in _OPEN or t.status is TrialStatus.PENDING for t in trials),
        planned_trials=design.trial_count,
        trial_seconds=protocol.trial_seconds,
        early_end=protocol.early_end,
        interrupted_policy=protocol.interrupted,
        scale=design.scale,
        trials=trials,
        notes=tuple(n for n in notes if n.trial_id is None),
    )


def audit_entry(row: sqlite3.Row) -> AuditEntry:
    return AuditEntry(
        entry_id=int(row["entry_id"]),
        session_id=row["session_id"],
        at=row["at"],
        actor=row["actor"],
        action=row["action"],
        trial_id=row["trial_id"],
        before=json.loads(row["before_json"]),
        after=json.loads(row["after_json"]),
        detail=row["detail"],
    )


def experiment_summary(design: ExperimentDesign) -> ExperimentSummary:
    spec = design.spec
    return ExperimentSummary(
        name=spec.name,
        version=spec.version,
        title=spec.title,
        description=spec.description,
        source=design.source,
        factors={symbol: tuple(levels) for symbol, levels in spec.factors.items()},
        fixed=dict(spec.fixed),
        combination_count=len(design.combinations),
        sets=spec.protocol.sets,
        planned_trials=design.trial_count,
        trial_seconds=spec.protocol.trial_seconds,
        early_end=spec.protocol.early_end,
        interrupted_policy=spec.protocol.interrupted,
        scale=design.scale,
    )
