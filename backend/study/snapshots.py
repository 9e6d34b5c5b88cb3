"""Frozen snapshots of sessions, trials, ratings, link quality and the audit log, as the store
hands them to the API. A snapshot is a copy: changing the session later does not change it.

Timestamps are ISO 8601 strings in UTC with milliseconds (``2026-12-12T09:30:00.123Z``).
"""

from __future__ import annotations

from dataclasses import dataclass

from backend.model.params import StickSlipParams
from backend.model.render import RenderModel, from_stick_slip
from backend.study.scale import RatingScale
from backend.study.states import SessionState, TrialStatus


@dataclass(frozen=True, slots=True)
class Note:
    note_id: int
    trial_id: str | None
    text: str
    actor: str
    at: str


@dataclass(frozen=True, slots=True)
class TrialQuality:
    """How well the device link carried one trial (recorded by the controller at its end).

    Attributes:
        ticks: control-loop ticks of the trial.
        new_sample_fraction: fraction of ticks that got a new device sample (0–1; ~0.96 on a
            clean link). Exported as ``link_quality``.
        longest_gap_ms: the longest time without a new sample, in ms.
        bad_frames / crc_errors: frames dropped as malformed / with a bad checksum.
        saturated_ticks: ticks whose commanded torque was clipped to the device limit.
        degraded: the controller flagged the trial (a threshold of the device profile).
    """

    ticks: int
    new_sample_fraction: float
    longest_gap_ms: float
    bad_frames: int
    crc_errors: int
    saturated_ticks: int
    degraded: bool


@dataclass(frozen=True, slots=True)
class TrialView:
    """One trial (one presentation of one combination) of a session.

    Attributes:
        overall_index: 1-based position in the session's run order (1..54 for the paper when
            nothing was interrupted; a re-queued attempt adds a position).
        set_number / index_in_set: the set (repetition) and the 1-based position within it.
        combination: index into the design's combination list.
        model: the render model the trial renders.
        params: the paper model's parameters (J kg·m², k_r N·m/rad, T_k N·m, T_smax N·m) when
            the model is the paper's crepitus-only model, else None.
        repeat_of: the trial this attempt repeats (after an interruption or void), if any.
        reason: why the trial was interrupted or voided.
        has_telemetry: its full-rate trace is stored.
        trace_missing: the trial ran (it has a start and is no longer running) but no trace is
            stored, e.g. the controller returned none or the disk refused it; the audit log says
            why.
        quality: the link quality of the trial, when the controller measured it.
        render_model: the render model stored with the trial (None for a trial stored before
            models were); ``params`` is None when it is not the paper's crepitus-only model.
    """

    trial_id: str
    session_id: str
    overall_index: int
    set_number: int
    index_in_set: int
    combination: int
    params: StickSlipParams | None
    status: TrialStatus
    rating: float | None
    rating_time: str | None
    started_at: str | None
    ended_at: str | None
    repeat_of: str | None
    reason: str | None
    has_telemetry: bool
    trace_missing: bool
    quality: TrialQuality | None
    notes: tuple[Note, ...]
    model: RenderModel | None = None
    case: str | None = None  # training mode: the case set's case id (backend/study/cases.py)

    @property
    def render_model(self) -> RenderModel:
        """What the controller renders: ``model``, else the crepitus-only model of params."""
        if self.model is not None:
            return self.model
        if self.params is None:
            raise ValueError(f"trial {self.trial_id} has neither a model nor parameters")
        return from_stick_slip(self.params)


@dataclass(frozen=True, slots=True)
class SessionView:
    """Everything a UI needs about one session.

    ``current_trial`` is the running trial, the one awaiting its rating, or the next pending one
    (the first unrated trial); ``None`` once completed.
    """

    session_id: str
    participant: str
    experiment: str
    experiment_version: str
    experiment_title: str
    seed: int
    state: SessionState
    paused_from: SessionState | None
    created_at: str
    updated_at: str
    current_trial: TrialView | None
    rated_count: int
    remaining_count: int
    planned_trials: int
    trial_seconds: float
    early_end: bool
    interrupted_policy: str
    scale: RatingScale
    trials: tuple[TrialView, ...]
    notes: tuple[Note, ...]


@dataclass(frozen=True, slots=True)
class RatingReceipt:
    """Proof that a rating is committed. ``replayed`` is true for a retried submission."""

    rating_id: int
    session_id: str
    trial_id: str
    value: float
    idempotency_key: str
    recorded_at: str
    replayed: bool
    session_state: SessionState


@dataclass(frozen=True, slots=True)
class AuditEntry:
    """One append-only audit record: when, who (role), what, state before and after."""

    entry_id: int
    session_id: str
    at: str
    actor: str
    action: str
    trial_id: str | None
    before: dict[str, object]
    after: dict[str, object]
    detail: str | None


@dataclass(frozen=True, slots=True)
class ExperimentSummary:
    name: str
    version: str
    title: str
    description: str
    source: str
    factors: dict[str, tuple[float, ...]]
    fixed: dict[str, float]
    combination_count: int
    sets: int
    planned_trials: int
    trial_seconds: float
    early_end: bool
    interrupted_policy: str
    scale: RatingScale
    kind: str = "grid"  # the design's kind: grid, optimize or threshold
