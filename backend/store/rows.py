"""Trials as long-format rows: one row per trial, session constants repeated.

Used by the CSV export and by :func:`backend.store.public.read_ratings`, so both carry the same
columns (docs/interfaces.md, "Ratings CSV"). Values keep their types (numbers as numbers, None
when empty, booleans for ``trace_missing`` and ``degraded``); the CSV writer formats them.
"""

from __future__ import annotations

import json
import sqlite3
from typing import Final

from backend.store import records, repository
from backend.store.records import TrialRecord
from backend.study.adaptive.lab import design_from_json

#: Link-quality columns: ``link_quality`` is the fraction of ticks with a new sample (0–1),
#: ``degraded`` the controller's flag; all empty for a trial without recorded quality.
QUALITY_COLUMNS: Final = (
    "link_quality",
    "degraded",
    "ticks",
    "longest_gap_ms",
    "bad_frames",
    "crc_errors",
    "saturated_ticks",
)

#: Export columns, in order. ``rating`` is empty when the trial was not rated; ``notes`` holds
#: the trial's notes, oldest first, separated by `` | ``. ``T_k``, ``T_smax``, ``J``, ``k_r``
#: are the paper model's, empty when the trial rendered a composed model; ``preset`` is the
#: preset the trial's model was built from (empty if none) and ``model`` the whole render model
#: as JSON (``RenderModel.as_dict``: ``{"component": [{"kind", "name", parameters…}, …]}``).
EXPORT_COLUMNS: Final = (
    "participant",
    "session_id",
    "experiment",
    "experiment_version",
    "seed",
    "set",
    "index_in_set",
    "overall_index",
    "T_k",
    "T_smax",
    "J",
    "k_r",
    "rating",
    "scale_min",
    "scale_max",
    "scale_step",
    "rating_time",
    "trial_start",
    "trial_end",
    "status",
    "trial_id",
    "combination",
    "repeat_of",
    "reason",
    "trace_missing",
    *QUALITY_COLUMNS,
    "notes",
    "preset",
    "model",
)

NOTE_SEPARATOR: Final = " | "


def _quality_cells(record: TrialRecord) -> dict[str, object]:
    quality = record.quality
    if quality is None:
        return dict.fromkeys(QUALITY_COLUMNS)
    return {
        "link_quality": quality.new_sample_fraction,
        "degraded": quality.degraded,
        "ticks": quality.ticks,
        "longest_gap_ms": quality.longest_gap_ms,
        "bad_frames": quality.bad_frames,
        "crc_errors": quality.crc_errors,
        "saturated_ticks": quality.saturated_ticks,
    }


def export_rows(connection: sqlite3.Connection, session_id: str) -> list[dict[str, object]]:
    """Long-format rows of one session, keyed by :data:`EXPORT_COLUMNS`."""
    session = repository.session(connection, session_id)
    # The rating scale of the session's own stored design, so that each row says what its
    # rating means (a 1–3 scale in steps of 0.05, or 0–10 in steps of 1, …).
    scale = design_from_json(session.design_json, f"session {session_id} (stored design)").scale
    notes: dict[str, list[str]] = {}
    for note in records.notes(connection, session_id):
        if note.trial_id is not None:
            notes.setdefault(note.trial_id, []).append(note.text)
    rows: list[dict[str, object]] = []
    for record in records.trial_records(connection, session_id):
        trial = record.row
        row: dict[str, object] = {
            "participant": session.participant,
            "session_id": session_id,
            "experiment": session.experiment,
            "experiment_version": session.experiment_version,
            "seed": session.seed,
            "set": trial.set_number,
            "index_in_set": record.index_in_set,
            "overall_index": record.overall_index,
            **{symbol: record.params.get(symbol) for symbol in ("T_k", "T_smax", "J", "k_r")},
            "rating": record.rating,
            "scale_min": scale.minimum,
            "scale_max": scale.maximum,
            "scale_step": scale.step,
            "rating_time": record.rating_time,
            "trial_start": trial.started_at,
            "trial_end": trial.ended_at,
            "status": trial.status.value,
            "trial_id": trial.trial_id,
            "combination": trial.combination,
            "repeat_of": trial.repeat_of,
            "reason": trial.reason,
            "trace_missing": record.trace_missing,
            **_quality_cells(record),
            "notes": NOTE_SEPARATOR.join(notes.get(trial.trial_id, [])) or None,
            "preset": record.model.get("name"),
            "model": json.dumps(record.model, sort_keys=True),
        }
        rows.append({column: row[column] for column in EXPORT_COLUMNS})
    return rows


def all_export_rows(connection: sqlite3.Connection) -> list[dict[str, object]]:
    """Rows of every session, sessions in creation order."""
    rows: list[dict[str, object]] = []
    for session_id in repository.session_ids(connection):
        rows.extend(export_rows(connection, session_id))
    return rows
