"""Typed request and response bodies of the API (they make the OpenAPI schema).

Request bodies are strict (:class:`_In`): no coercion, so a rating of ``true``, ``"2"`` or
``" 2.5 "`` and a confirmation of ``1`` are 422s naming the field, never saved as numbers.

Blinding is structural: the participant's models (:class:`ParticipantState`,
:class:`RatingAck`, :class:`PairingResult`) have no field that could carry a trial's
parameters, and forbid extra fields. Only :class:`TrialOut` has ``params``, and routes fill it
for the experimenter alone.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StringConstraints

from backend.api.tickets import TICKET_PATH_PATTERN
from backend.api.training_models import ParticipantTraining
from backend.study.inputs import PARTICIPANT_PATTERN


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _In(BaseModel):
    """A request body: unknown fields refused, no type coercion (strict)."""

    model_config = ConfigDict(extra="forbid", strict=True)


#: Not only whitespace (it is stripped): the schema says so, so clients can know. Whitespace
#: as the study layer strips it (Python's ``str.strip``): the regex ``\s`` plus the four
#: separators U+001C–U+001F, which ``str.strip`` removes and the regex does not count.
_SOME_TEXT = r"[^\s\x1c-\x1f]"

Reason = Annotated[
    str, StringConstraints(strip_whitespace=True, min_length=1, max_length=500, pattern=_SOME_TEXT)
]


class ErrorOut(_Model):
    """Every error: ``error`` (a kind), ``detail`` (what was wrong), ``accepted`` (what is)."""

    error: str
    detail: str
    accepted: str | None = None


class Health(_Model):
    status: Literal["ok"]
    version: str


class WhoAmI(_Model):
    role: Literal["experimenter", "participant", "observer"]
    session_id: str | None
    auth_required: bool


class DeviceStatusOut(_Model):
    """The device panel: mode, link, loop rate (Hz), lateness (ms), faults."""

    device_kind: str
    connected: bool
    running: bool
    torque_enabled: bool
    estopped: bool
    faults: list[str]
    loop_rate_hz: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    overruns: int
    in_trial: bool
    link_bad_frames: int = Field(description="Frames the host refused since the link opened.")
    link_crc_errors: int = Field(description="Of those, frames with a CRC error.")
    last_trial_quality: TrialQualityOut | None = Field(
        description="The link quality of the last trial the controller ended; null before one."
    )
    renderer: str | None = Field(
        None,
        description="What renders the running trial, else the last one started: 'device' (the "
        "firmware renders the model, the host sends heartbeats) or 'host' (the 1 kHz loop); "
        "null before the first trial.",
    )
    render_rate_hz: float = Field(
        0.0, description="The rate of that renderer [Hz]; 0 before the first trial."
    )


def _json_boolean(value: object) -> object:
    if not isinstance(value, bool):
        raise ValueError(f"must be the JSON literal true, got {value!r}")
    return value


class ClearEstopIn(_In):
    # Literal[True] alone lets 1 through (1 == True); the validator insists on a boolean.
    confirm: Annotated[Literal[True], BeforeValidator(_json_boolean)] = Field(
        description="Must be true: clearing the e-stop is deliberate."
    )


class ParamsOut(_Model):
    """A trial's model: T_k (N·m), T_smax (N·m), J (kg·m²), k_r (N·m/rad)."""

    T_k: float
    T_smax: float
    J: float
    k_r: float


class ExperimentOut(_Model):
    """An experiment file; an invalid one has ``valid: false``, its ``error`` and no design."""

    name: str
    valid: bool = True
    error: str | None = Field(None, description="Why the file is not usable (invalid only).")
    version: str | None
    title: str | None
    description: str | None
    trial_count: int | None
    sets: int | None
    trial_seconds: float | None


class AnchorOut(_Model):
    """One anchor statement of the rating scale, at ``value``."""

    value: float
    text: str


class ScaleOut(_Model):
    """The session's rating scale, from its experiment file (``[scale]``).

    A rating is ``min + k·step`` for a whole k, up to ``max``; shown with ``decimals`` places.
    """

    min: float
    max: float
    step: float
    decimals: int = Field(description="Decimal places a rating is shown and stored with.")
    anchors: list[AnchorOut] = Field(description="Lowest value first.")


class SessionIn(_In):
    experiment: Annotated[str, StringConstraints(min_length=1, max_length=200)]
    participant: Annotated[
        str,
        StringConstraints(
            strip_whitespace=True, min_length=1, max_length=32, pattern=PARTICIPANT_PATTERN
        ),
    ] = Field(description="A pseudonymous participant code such as P01.")
    mode: Literal["practice", "exam", "grading"] | None = Field(
        None,
        description="A case set's session mode, if not its file's (training, issue 13).",
    )


class NoteOut(_Model):
    text: str
    actor: str
    at: str


class TrialQualityOut(_Model):
    """How well the device link carried the trial (see docs/storage.md, "Link quality")."""

    ticks: int
    new_sample_fraction: float = Field(description="Ticks with a new sample, 0–1.")
    longest_gap_ms: float
    bad_frames: int
    crc_errors: int
    saturated_ticks: int
    degraded: bool


class TrialOut(_Model):
    id: str
    overall_index: int
    set_index: int
    index_in_set: int
    status: str
    rating: float | None
    started_at: str | None
    ended_at: str | None
    reason: str | None
    params: ParamsOut | None = Field(None, description="Experimenter only.")
    model: dict[str, Any] | None = Field(
        None,
        description=(
            "The trial's render model (RenderModel.as_dict(): its components and their "
            "parameters, and the preset's name); experimenter only."
        ),
    )
    case: str | None = Field(None, description="Training mode's case id; experimenter only.")
    notes: list[NoteOut]
    trace_missing: bool = Field(
        False, description="The trial ran but no trace is stored (the audit log says why)."
    )
    quality: TrialQualityOut | None = Field(None, description="Link quality, when measured.")


SessionPhase = Literal["idle", "running", "awaiting_rating", "paused", "complete"]


class SessionOut(_Model):
    id: str
    experiment: str
    experiment_title: str
    participant: str
    status: str
    phase: SessionPhase
    total_trials: int
    done_trials: int
    set_count: int
    current_trial: TrialOut | None
    seconds_left: float | None = Field(description="Of the running trial, in s.")
    trial_seconds: float
    tablets_paired: Annotated[int, Field(description="Tablets paired with this session.")] = 0
    scale: ScaleOut
    trials: list[TrialOut]


class ReasonIn(_In):
    reason: Reason


class NoteIn(_In):
    text: Annotated[
        str,
        StringConstraints(strip_whitespace=True, min_length=1, max_length=2000, pattern=_SOME_TEXT),
    ]


class PairingOut(_Model):
    """A one-use code for a participant tablet, its link and the link as an SVG QR code."""

    code: str
    url: str
    qr_svg: str
    expires_at: float = Field(description="Unix time in s.")


class PairIn(_In):
    code: Annotated[str, StringConstraints(min_length=1, max_length=16)]


class PairingResult(_Model):
    token: str
    session_id: str
    expires_at: float


class ObserverOut(_Model):
    token: str
    url: str
    expires_at: float


ParticipantPhase = Literal["waiting", "trial", "rating", "done"]


class TwoIntervalOut(_Model):
    """A threshold session's two-interval trial as the participant's screen times it: the
    interval and pause lengths and the question asked after both. Never the stimuli, nor
    which interval holds the comparison."""

    interval_seconds: float = Field(description="Each interval's length [s].")
    pause_seconds: float = Field(description="The pause between the intervals [s].")
    question: str = Field(description="Asked after both intervals, e.g. 'Which was stronger?'.")
    first_value: float = Field(description="The answer value naming the first interval.")
    second_value: float = Field(description="The answer value naming the second interval.")


class ParticipantState(_Model):
    """What the participant's screen shows. Never the trial's parameters."""

    session_id: str
    phase: ParticipantPhase
    trial_id: str | None
    trial_number: int | None
    total_trials: int
    seconds_left: float | None
    saved_rating: float | None = Field(description="The last rating the server committed.")
    scale: ScaleOut
    training: ParticipantTraining | None = Field(
        default=None, description="Training mode: the questions, feedback, score; null for ratings."
    )
    two_interval: TwoIntervalOut | None = Field(
        default=None, description="Threshold sessions: the two-interval timing and question."
    )


class RatingIn(_In):
    trial_id: Annotated[str, StringConstraints(min_length=1, max_length=100)]
    value: float = Field(
        allow_inf_nan=False, description="On the session's scale (``scale`` of the state)."
    )
    idempotency_key: Annotated[str, StringConstraints(min_length=8, max_length=128)]


class RatingAck(_Model):
    """Sent only after the rating is committed."""

    trial_id: str
    value: float
    saved: Literal[True]
    duplicate: bool


class ReportOut(_Model):
    """Where the freshly written analysis report is, and how long the analysis took (s)."""

    url: str
    seconds: float


class AuditOut(_Model):
    at: str
    actor: str
    action: str
    trial_id: str | None
    detail: str | None


class TicketIn(_In):
    path: Annotated[
        str, StringConstraints(min_length=1, max_length=300, pattern=TICKET_PATH_PATTERN)
    ] = Field(
        description="The exact path the ticket opens once: /api/sessions/<id>/export.csv, "
        "/api/sessions/<id>/trials/<trial>/trace.csv, /api/report/<file> or /api/live."
    )


class TicketOut(_Model):
    """A single-use ticket: append ``?ticket=<ticket>`` to ``path`` within 60 s."""

    ticket: str
    path: str
    expires_at: str = Field(description="ISO-8601 UTC time after which it is refused.")


class TokenOut(_Model):
    """A paired tablet's or an observer's token, by its public id (never the token)."""

    id: str
    created_at: str = Field(description="ISO-8601 UTC.")
    expires_at: str | None = Field(description="ISO-8601 UTC; null: no expiry.")
    last_seen_at: str | None = Field(description="ISO-8601 UTC; null: never used.")
