"""Building the frozen snapshots (:mod:`backend.study.snapshots`) from typed rows."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Sequence
from dataclasses import replace
from functools import lru_cache
from typing import Final, TypeGuard

from backend.model import render
from backend.model.params import StickSlipParams
from backend.store import records
from backend.store.records import TrialRecord
from backend.store.repository import SessionRow
from backend.study.design import ExperimentDesign
from backend.study.snapshots import ExperimentSummary, Note, SessionView, TrialView
from backend.study.states import TrialStatus

_OPEN = {TrialStatus.RUNNING, TrialStatus.AWAITING_RATING}
#: Distinct stored render models kept built (a grid design has 27, a case set tens; a grinding
#: component's angle table is about 80 kB).
MODELS_KEPT: Final = 128


@lru_cache(maxsize=MODELS_KEPT)
def _built_model(stored: str) -> render.RenderModel:
    """The render model of a trial's stored ``model_json``, built once per distinct text:
    models are immutable, and building one (a grinding component's angle table of some 800
    parameter sets) took most of a session read, which the console repeats every 0.3 s."""
    return render.from_dict(json.loads(stored))


def _trial_model(record: TrialRecord) -> render.RenderModel:
    stored = record.row.model_json
    return _built_model(stored) if stored is not None else render.from_dict(record.model)


def trial_view(record: TrialRecord, notes: tuple[Note, ...]) -> TrialView:
    row = record.row
    return TrialView(
        trial_id=row.trial_id,
        session_id=row.session_id,
        overall_index=record.overall_index,
        set_number=row.set_number,
        index_in_set=record.index_in_set,
        combination=row.combination,
        params=StickSlipParams.from_symbols(record.params) if record.params else None,
        status=row.status,
        rating=record.rating,
        rating_time=record.rating_time,
        started_at=row.started_at,
        ended_at=row.ended_at,
        repeat_of=row.repeat_of,
        reason=row.reason,
        has_telemetry=record.has_telemetry,
        trace_missing=record.trace_missing,
        quality=record.quality,
        notes=notes,
        model=_trial_model(record),
    )


def session_view(
    connection: sqlite3.Connection, session: SessionRow, design: ExperimentDesign
) -> SessionView:
    notes = tuple(records.notes(connection, session.session_id))
    trials = tuple(
        trial_view(record, tuple(n for n in notes if n.trial_id == record.row.trial_id))
        for record in records.trial_records(connection, session.session_id)
    )
    if design.spec.cases:  # training mode: name each trial's case (experimenter views only)
        cases = design.spec.cases
        trials = tuple(replace(t, case=cases[t.combination].id) for t in trials)
    current = next((t for t in trials if t.status in _OPEN), None)
    if current is None:
        current = next((t for t in trials if t.status is TrialStatus.PENDING), None)
    protocol = design.spec.protocol
    return SessionView(
        session_id=session.session_id,
        participant=session.participant,
        experiment=session.experiment,
        experiment_version=session.experiment_version,
        experiment_title=design.spec.title,
        seed=session.seed,
        state=session.state,
        paused_from=session.paused_from,
        created_at=session.created_at,
        updated_at=session.updated_at,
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


def _is_number(value: object) -> TypeGuard[float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _numbers(levels: Sequence[object]) -> tuple[float, ...] | None:
    """The levels as floats if they are all numbers (the summary's factors), else None."""
    numbers = [float(v) for v in levels if _is_number(v)]
    return tuple(numbers) if len(numbers) == len(levels) else None


def experiment_summary(design: ExperimentDesign) -> ExperimentSummary:
    spec = design.spec
    return ExperimentSummary(
        name=spec.name,
        version=spec.version,
        title=spec.title,
        description=spec.description,
        source=design.source,
        factors={
            name: numbers
            for name, levels in spec.factors.items()
            if (numbers := _numbers(levels)) is not None
        },
        fixed={name: float(v) for name, v in spec.fixed.items() if _is_number(v)},
        combination_count=len(design.models) or len(design.combinations),
        sets=spec.protocol.sets,
        planned_trials=design.trial_count,
        trial_seconds=spec.protocol.trial_seconds,
        early_end=spec.protocol.early_end,
        interrupted_policy=spec.protocol.interrupted,
        scale=design.scale,
        kind=design.kind,
    )
