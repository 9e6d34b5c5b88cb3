"""The controller's status snapshot, what the API's device page and the lab runtime read."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """A snapshot of the controller, safe to serialise. Lateness in ms.

    ``period_histogram`` pairs each bin's upper edge [ms] with its count since start.
    ``link_bad_frames`` and ``link_crc_errors`` count the link's losses since the device was
    opened; ``last_trial_quality`` is the quality of the last trial collected with
    ``end_trial`` (keys of :data:`backend.model.trace.QUALITY_KEYS`), None before one.
    ``renderer`` (``"host"`` or ``"device"``) and ``render_rate_hz`` [Hz] say what renders
    the running trial, else the last one started; None and 0 before the first trial.
    ``trial_recorded_s`` [s] is how long the running trial has run on the loop, from its first
    recorded row to its last (0 before its second row and when none runs).
    """

    device_kind: str
    connected: bool
    running: bool
    torque_enabled: bool
    trial_key: str | None
    estopped: bool
    faults: tuple[str, ...]
    loop_rate_hz: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    overruns: int
    period_histogram: tuple[tuple[float, int], ...]
    link_bad_frames: int = 0
    link_crc_errors: int = 0
    last_trial_quality: Mapping[str, float] | None = None
    renderer: str | None = None
    render_rate_hz: float = 0.0
    trial_recorded_s: float = 0.0
