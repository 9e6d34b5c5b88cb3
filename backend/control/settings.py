"""Settings of the real-time controller (immutable; read once when the controller starts)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from backend.hardware.profile import DeviceProfile


@dataclass(frozen=True, slots=True)
class ControlSettings:
    """How the 1 kHz loop runs and where the safety limits sit.

    Limits left as None come from the device profile (``profile``, else the device's own
    ``profile`` attribute, else the default profile file).

    Attributes:
        rate_hz: loop rate [Hz] (1 kHz: the haptic servo rate).
        velocity_cutoff_hz: cut-off of the filtered differentiation for φ̇ [Hz].
        acceleration_cutoff_hz: cut-off of the φ̈ estimate for eq. 3's J·θ̈ term [Hz].
        torque_limit: joint torque saturation [N·m]; None = the profile's current limit × N·k_t·η.
        current_limit: hard current limit the supervisor enforces [A]; None = profile.
        joint_min: lowest allowed φ [rad]; None = profile.
        joint_max: highest allowed φ [rad]; None = profile.
        velocity_limit: largest allowed |φ̇| [rad/s]; None = profile.
        stale_sample_ms: no fresh sample for this long → zero command and a fault [ms].
        start_timeout_s: how long ``start`` waits for the first sample [s].
        max_trial_s: the full-rate recording buffer holds this much [s]; then ``truncated``.
        live_rate_hz: rate of the decimated live stream pushed to browsers [Hz].
        live_batch: live samples per batch; batch period = live_batch / live_rate_hz s.
        switch_interval_s: ``sys.setswitchinterval`` applied at start (process-wide) so other
            Python threads hand the GIL back sooner; None leaves the interpreter default (5 ms).
        realtime_priority: ask for ``SCHED_FIFO`` at this priority for the loop thread
            (granted to root / CAP_SYS_NICE; silently normal otherwise); None = don't ask.
        lock_to_samples: phase-lock the ticks to a streaming device's sample arrivals
            (``SamplePhaseLock``), so each command follows its sample by ``sample_phase_ms``.
            Only used with devices that stream (``streams_samples`` True, the serial devices).
        sample_phase_ms: wanted delay from a sample's arrival to the tick that uses it [ms].
        renderer: ``"auto"`` renders on the device whenever its handshake offers it (the
            default: immune to host stalls), ``"host"`` always renders the Python model in this
            loop (the reference, and the baseline the benchmarks compare with).
        profile: the device profile; None = the device's or the default.
    """

    rate_hz: float = 1000.0
    velocity_cutoff_hz: float = 50.0
    acceleration_cutoff_hz: float = 20.0
    torque_limit: float | None = None
    current_limit: float | None = None
    joint_min: float | None = None
    joint_max: float | None = None
    velocity_limit: float | None = None
    stale_sample_ms: float = 15.0
    start_timeout_s: float = 2.0
    max_trial_s: float = 120.0
    live_rate_hz: float = 200.0
    live_batch: int = 2
    switch_interval_s: float | None = 0.0001
    realtime_priority: int | None = 60
    lock_to_samples: bool = True
    sample_phase_ms: float = 0.3
    renderer: str = "auto"
    profile: DeviceProfile | None = None

    def __post_init__(self) -> None:
        if self.renderer not in ("auto", "host"):
            raise ValueError(
                f"ControlSettings.renderer must be 'auto' or 'host', got {self.renderer!r}"
            )
        positive = {
            "rate_hz": self.rate_hz,
            "velocity_cutoff_hz": self.velocity_cutoff_hz,
            "acceleration_cutoff_hz": self.acceleration_cutoff_hz,
            "stale_sample_ms": self.stale_sample_ms,
            "start_timeout_s": self.start_timeout_s,
            "max_trial_s": self.max_trial_s,
            "live_rate_hz": self.live_rate_hz,
        }
        for name in ("torque_limit", "current_limit", "velocity_limit", "switch_interval_s"):
            value = getattr(self, name)
            if value is not None:
                positive[name] = value
        for name, value in positive.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"ControlSettings.{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ControlSettings.{name} must be finite and > 0, got {value!r}")
        if not 0.0 <= self.sample_phase_ms < 1000.0 / self.rate_hz:
            raise ValueError(
                f"ControlSettings.sample_phase_ms must be in [0, period), got "
                f"{self.sample_phase_ms!r}"
            )
        if self.live_rate_hz > self.rate_hz:
            raise ValueError(
                f"ControlSettings.live_rate_hz ({self.live_rate_hz}) must not exceed "
                f"rate_hz ({self.rate_hz})"
            )
        if not isinstance(self.live_batch, int) or self.live_batch < 1:
            raise ValueError(
                f"ControlSettings.live_batch must be an integer ≥ 1, got {self.live_batch!r}"
            )
        if self.realtime_priority is not None and not (
            isinstance(self.realtime_priority, int) and 1 <= self.realtime_priority <= 99
        ):
            raise ValueError(
                f"ControlSettings.realtime_priority must be an integer 1–99 or None, got "
                f"{self.realtime_priority!r}"
            )
        if (
            self.joint_min is not None
            and self.joint_max is not None
            and not self.joint_min < self.joint_max
        ):
            raise ValueError(
                f"ControlSettings.joint_min ({self.joint_min}) must be < joint_max "
                f"({self.joint_max})"
            )

    @property
    def period_s(self) -> float:
        """The nominal loop period [s]."""
        return 1.0 / self.rate_hz
