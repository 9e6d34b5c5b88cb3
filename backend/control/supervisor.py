"""The safety supervisor: the checks every control period runs before any torque is commanded.

Each check returns a fault reason (a short string) or None; the controller latches the reason,
commands zero current with the output disabled, and cuts a running trial. The supervisor is
immutable and pure (time passed in), so each check is tested on its own.

Checks: stale or missing samples, device fault flags, NaN/inf anywhere in the measured or
computed signals, the joint angle range, the joint velocity limit, and the current limit.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from backend.hardware.device import DeviceFault, Sample, fault_names

#: Every fault bit but the e-stop, as a plain int.
_NOT_ESTOP = ~int(DeviceFault.ESTOP)


class ControlFlag(enum.IntFlag):
    """Per-tick status bits recorded in the telemetry ``flags`` column."""

    NONE = 0
    TORQUE_ENABLED = 1 << 0  #: a non-zero command was allowed this tick
    ESTOPPED = 1 << 1
    FAULTED = 1 << 2  #: a controller fault is latched
    NEW_SAMPLE = 1 << 3  #: the device produced a new sample since the previous tick
    SATURATED = 1 << 4  #: the joint torque hit the saturation limit
    STALE = 1 << 5  #: no fresh sample
    DEVICE_FAULT = 1 << 6  #: the device reports a latched fault
    OVERRUN = 1 << 7  #: this tick came more than a period late
    CLEARING = 1 << 8  #: a fault/e-stop clear is being sent to the device


@dataclass(frozen=True, slots=True)
class SafetySupervisor:
    """Limits the loop enforces.

    Attributes:
        current_limit: largest |motor current| ever commanded [A].
        joint_min: lowest allowed φ [rad].
        joint_max: highest allowed φ [rad].
        velocity_limit: largest allowed |φ̇| [rad/s].
        stale_s: a sample older than this is stale [s] (host rendering, and between trials).
        render_stale_s: the stale limit while the device renders the trial itself [s]: the
            device's render watchdog (profile ``render_watchdog_ms``). The host's commands are
            then only heartbeats and the device keeps presenting the torque through a host
            stall, so a late sample is no reason to cut the trial until the device itself
            would stop. Never tighter than ``stale_s``; None = ``stale_s``.
    """

    current_limit: float
    joint_min: float
    joint_max: float
    velocity_limit: float
    stale_s: float
    render_stale_s: float | None = None

    def stale_limit(self, device_rendering: bool) -> float:
        """The stale-sample limit [s]: ``render_stale_s`` while the device renders."""
        if device_rendering and self.render_stale_s is not None:
            return max(self.stale_s, self.render_stale_s)
        return self.stale_s

    def check_sample(
        self, sample: Sample | None, now: float, device_rendering: bool = False
    ) -> str | None:
        """Missing or stale sample (``now`` on the loop's clock [s]).

        ``device_rendering``: the running trial is rendered on the device, so the limit is
        :meth:`stale_limit` (the device's render watchdog) instead of ``stale_s``. A sample
        exactly at the limit is still fresh: the ages are differences of float seconds, so they
        are compared with 1 ns of slack for the rounding.
        """
        if sample is None:
            return "no_samples"
        age = now - sample.host_time
        limit = self.stale_limit(device_rendering)
        if age > limit + 1e-9:
            return (
                f"stale_samples: latest sample {age * 1e3:.0f} ms old (limit {limit * 1e3:.0f} ms)"
            )
        return None

    @staticmethod
    def check_device(faults: int) -> str | None:
        """Device fault flags other than the e-stop (which the controller handles as e-stop)."""
        other = faults & _NOT_ESTOP  # an int mask: IntFlag arithmetic costs µs every tick
        if other:
            return "device_fault: " + ", ".join(fault_names(other))
        return None

    def check_motion(self, phi: float, phi_dot: float, phi_ddot: float) -> str | None:
        """NaN guard on the measured motion, then the angle range and velocity limit."""
        if not (math.isfinite(phi) and math.isfinite(phi_dot) and math.isfinite(phi_ddot)):
            return "nan: non-finite joint angle, velocity or acceleration"
        if not self.joint_min <= phi <= self.joint_max:
            return (
                f"joint_angle_range: φ = {phi:.3f} rad outside "
                f"[{self.joint_min:.3f}, {self.joint_max:.3f}] rad"
            )
        if abs(phi_dot) > self.velocity_limit:
            return (
                f"velocity_limit: |φ̇| = {abs(phi_dot):.2f} rad/s over "
                f"{self.velocity_limit:.2f} rad/s"
            )
        return None

    def check_command(self, torque: float, current: float) -> str | None:
        """NaN guard on the model torque and current, then the current limit."""
        if not (math.isfinite(torque) and math.isfinite(current)):
            return "nan: non-finite model torque or current command"
        if abs(current) > self.current_limit * (1.0 + 1e-9):
            return f"current_limit: |I| = {abs(current):.3f} A over {self.current_limit:.3f} A"
        return None
