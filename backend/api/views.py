"""Turning the study engine's frozen views into API models, per role.

Only :func:`session_out` with ``reveal_params=True`` (experimenter routes) copies parameters.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from datetime import UTC, datetime

from backend.api.models import (
    AnchorOut,
    NoteOut,
    ParamsOut,
    ParticipantPhase,
    ParticipantState,
    ScaleOut,
    SessionOut,
    SessionPhase,
    TokenOut,
    TrialOut,
    TrialQualityOut,
)
from backend.store.tokens import TokenRecord
from backend.study.scale import RatingScale
from backend.study.snapshots import SessionView, TrialView
from backend.study.states import SessionState, TrialStatus

_PHASE: dict[SessionState, SessionPhase] = {
    SessionState.CREATED: "idle",
    SessionState.READY: "idle",
    SessionState.RUNNING: "running",
    SessionState.AWAITING_RATING: "awaiting_rating",
    SessionState.PAUSED: "paused",
    SessionState.COMPLETED: "complete",
}

_PARTICIPANT_PHASE: dict[SessionState, ParticipantPhase] = {
    SessionState.RUNNING: "trial",
    SessionState.AWAITING_RATING: "rating",
    SessionState.COMPLETED: "done",
}


def scale_out(scale: RatingScale) -> ScaleOut:
    """The experiment's rating scale, as the participant's screen and the console show it."""
    return ScaleOut(
        min=scale.minimum,
        max=scale.maximum,
        step=scale.step,
        decimals=scale.decimals,
        anchors=[AnchorOut(value=a.value, text=a.text) for a in scale.anchors],
    )


def trial_out(trial: TrialView, reveal_params: bool) -> TrialOut:
    params = None
    if reveal_params and trial.params is not None:  # None: a composed model
        symbols = trial.params.as_symbols()
        params = ParamsOut(
            T_k=symbols["T_k"], T_smax=symbols["T_smax"], J=symbols["J"], k_r=symbols["k_r"]
        )
    has_model = trial.model is not None or trial.params is not None
    return TrialOut(
        id=trial.trial_id,
        overall_index=trial.overall_index,
        set_index=trial.set_number,
        index_in_set=trial.index_in_set,
        status=trial.status.value,
        rating=trial.rating,
        started_at=trial.started_at,
        ended_at=trial.ended_at,
        reason=trial.reason,
        params=params,
        model=trial.render_model.as_dict() if reveal_params and has_model else None,
        case=trial.case if reveal_params else None,
        notes=[NoteOut(text=n.text, actor=n.actor, at=n.at) for n in trial.notes],
        trace_missing=trial.trace_missing,
        quality=None if trial.quality is None else TrialQualityOut(**asdict(trial.quality)),
    )


def session_out(
    view: SessionView, seconds_left: float | None, trial_seconds: float, reveal_params: bool
) -> SessionOut:
    current = view.current_trial
    return SessionOut(
        id=view.session_id,
        experiment=view.experiment,
        experiment_title=view.experiment_title,
        participant=view.participant,
        status=view.state.value,
        phase=_PHASE[view.state],
        total_trials=view.planned_trials,
        done_trials=view.rated_count,
        set_count=max((t.set_number for t in view.trials), default=0),
        current_trial=None if current is None else trial_out(current, reveal_params),
        seconds_left=seconds_left if view.state is SessionState.RUNNING else None,
        trial_seconds=trial_seconds,
        scale=scale_out(view.scale),
        trials=[trial_out(t, reveal_params) for t in view.trials],
    )


def participant_state(view: SessionView, seconds_left: float | None) -> ParticipantState:
    """The participant's screen: waiting, examining (with time left), rating, or done."""
    rated = [t for t in view.trials if t.status is TrialStatus.RATED and t.rating_time]
    last = max(rated, key=lambda t: t.rating_time or "", default=None)
    current = view.current_trial
    phase: ParticipantPhase = _PARTICIPANT_PHASE.get(view.state, "waiting")
    active = current is not None and phase in ("trial", "rating")
    return ParticipantState(
        session_id=view.session_id,
        phase=phase,
        trial_id=current.trial_id if active and current is not None else None,
        trial_number=current.overall_index if current is not None else None,
        total_trials=view.planned_trials,
        seconds_left=seconds_left if phase == "trial" else None,
        saved_rating=None if last is None else last.rating,
        scale=scale_out(view.scale),
    )


def iso(at: float | None) -> str | None:
    """``time.time()`` seconds as ISO-8601 UTC with milliseconds (None and ∞ stay None)."""
    if at is None or math.isinf(at):
        return None
    text = datetime.fromtimestamp(at, UTC).isoformat(timespec="milliseconds")
    return text.replace("+00:00", "Z")


def token_out(record: TokenRecord) -> TokenOut:
    return TokenOut(
        id=record.token_id,
        created_at=iso(record.created_at) or "",
        expires_at=iso(record.expires_at),
        last_seen_at=iso(record.last_seen_at),
    )
