"""Calibration of the joint zero and the gear friction by slow constant-velocity sweeps.

With the link free (no leg strapped in), a position controller drives the link up and down the
allowed range at a constant speed. At constant velocity the motor torque balances the gear
friction (sign of the motion) and the link's gravity (zero where the link hangs straight,
the joint zero)::

    τ_motor(φ_m, φ̇) = F·sign(φ̇) + G·sin(φ_m − δ)

where φ_m is the angle under the current profile and δ the zero error. Linear least squares in
(sin φ_m, cos φ_m, sign φ̇) gives F (the gear friction, N·m), G and δ = atan2(−b, a); the new
joint zero is the profile's plus δ. The sweep is one more ``update`` on the controller's
:class:`~backend.control.loop.ControlLoop` (no crepitus model), stepped on the given clock; the
device watchdog, the current limit, the angle range and stale-sample checks all stay in force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.clock import REAL_CLOCK, Clock
from backend.control.assembly import supervisor_for, wait_first_sample
from backend.control.errors import ControllerError
from backend.control.loop import ControlLoop
from backend.control.requests import LoopRequests, Trial
from backend.control.settings import ControlSettings
from backend.control.update import ZERO_OUTPUT, Measured, Output
from backend.hardware.device import Device
from backend.hardware.profile import DeviceProfile
from backend.hardware.realtime import realtime_section


class CalibrationError(RuntimeError):
    """The sweep could not be completed safely, or the data do not determine the result."""


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    """What the sweeps measured.

    Attributes:
        joint_zero: the new joint zero [rad] (profile's + the measured offset δ).
        zero_offset: δ, how far the profile's zero was off [rad].
        gear_friction: F, kinetic gear friction at the joint [N·m].
        gravity_torque: G, the free link's m·g·l [N·m] (sets how well δ is determined).
        residual_rms: RMS of the fit residual [N·m].
        samples: number of constant-velocity samples used.
    """

    joint_zero: float
    zero_offset: float
    gear_friction: float
    gravity_torque: float
    residual_rms: float
    samples: int

    def updated(self, profile: DeviceProfile) -> DeviceProfile:
        """``profile`` with the measured joint zero and gear friction."""
        return profile.with_updates(
            joint_zero=round(self.joint_zero, 6), gear_friction=round(self.gear_friction, 4)
        )


@dataclass(frozen=True, slots=True)
class SweepPlan:
    """Sweep settings. Angles in rad, speed in rad/s, gains in N·m/rad, N·m·s/rad, N·m/(rad·s).

    Attributes:
        low: lower end of the sweep; None = profile joint_min + margin.
        high: upper end; None = min(profile joint_max − margin, low + 1.5).
        speed: sweep speed (slow: inertia and damping effects stay small).
        settle: angle after each reversal excluded from the fit (transient).
        sweeps: up-and-down cycles.
        rate_hz: loop rate.
        kp, kd, ki: the tracking controller's gains.
        min_gravity: below this G [N·m] the zero cannot be measured.
        stale_ms: no fresh sample for this long stops the sweep [ms].
        realtime_priority: SCHED_FIFO priority asked for the calling thread during the sweep.
    """

    low: float | None = None
    high: float | None = None
    speed: float = 0.3
    settle: float = 0.2
    sweeps: int = 1
    rate_hz: float = 1000.0
    kp: float = 30.0
    kd: float = 1.5
    ki: float = 60.0
    min_gravity: float = 0.15
    stale_ms: float = 100.0
    realtime_priority: int | None = 60
    margin: float = 0.1


def _segments(start: float, low: float, high: float, sweeps: int) -> list[tuple[float, float]]:
    path = [(start, low)]
    for _ in range(sweeps):
        path += [(low, high), (high, low)]
    return path


def calibrate(
    device: Device,
    profile: DeviceProfile,
    plan: SweepPlan | None = None,
    clock: Clock = REAL_CLOCK,
) -> CalibrationResult:
    """Run the sweeps on an opened ``device`` and fit zero and friction.

    ``clock`` is the loop's time (a virtual clock steps the sweep without waiting). Raises
    :class:`CalibrationError` if a safety check trips or the data are insufficient.
    The device is left with zero current, disabled.
    """
    plan = plan or SweepPlan()
    low = plan.low if plan.low is not None else profile.joint_min + plan.margin
    high = plan.high if plan.high is not None else min(profile.joint_max - plan.margin, low + 1.5)
    if not profile.joint_min <= low < high <= profile.joint_max:
        raise CalibrationError(
            f"sweep [{low:.3f}, {high:.3f}] rad must lie inside the profile range "
            f"[{profile.joint_min:.3f}, {profile.joint_max:.3f}] rad"
        )
    with realtime_section(plan.realtime_priority if clock is REAL_CLOCK else None):
        rows = _sweep(device, profile, plan, low, high, clock)
    return _fit(rows, profile, plan)


class SweepUpdate:
    """The calibration sweep as the loop's ``update``: a PID tracking a constant-speed reference.

    The sweep keeps its own clock: it advances by the measured period but at most two periods a
    tick, so a host stall pauses the reference instead of making it jump ahead (a jump on the
    free link's small inertia would spike the velocity past its limit). Without a new sample it
    repeats the last command (the heartbeat). ``rows`` collects (φ_m [rad], direction, motor
    joint torque [N·m]) at constant velocity; ``done`` once every segment has run.
    """

    renderer = "host"

    def __init__(self, profile: DeviceProfile, plan: SweepPlan, low: float, high: float) -> None:
        self.profile = profile
        self.plan = plan
        self.low, self.high = low, high
        self.rows: list[tuple[float, float, float]] = []
        self.done = False
        self._segments: list[tuple[float, float]] | None = None
        self._index = 0
        self._elapsed = 0.0
        self._integral = 0.0
        self._last = ZERO_OUTPUT

    def update(self, measured: Measured, period: float) -> Output:
        plan = self.plan
        if self._segments is None:
            self._segments = _segments(measured.phi, self.low, self.high, plan.sweeps)
        self._elapsed += min(period, 2.0 / plan.rate_hz)
        begin, end = self._segments[self._index]
        duration = abs(end - begin) / plan.speed
        if self._elapsed > duration + 0.3:
            self._index += 1
            self._elapsed = 0.0
            self._integral = 0.0
            if self._index >= len(self._segments):
                self.done = True
                self._last = ZERO_OUTPUT
                return ZERO_OUTPUT
            begin, end = self._segments[self._index]
            duration = abs(end - begin) / plan.speed
        if not measured.new_sample:
            return self._last  # no new sample: repeat (heartbeat)
        self._last = self._track(measured, begin, end, duration)
        return self._last

    def _track(self, measured: Measured, begin: float, end: float, duration: float) -> Output:
        plan, profile = self.plan, self.profile
        direction = 1.0 if end > begin else -1.0
        phi, phi_dot = measured.phi, measured.phi_dot
        moving = self._elapsed < duration
        ref = begin + direction * plan.speed * min(self._elapsed, duration)
        ref_dot = direction * plan.speed if moving else 0.0
        steady = abs(phi_dot - ref_dot) < 0.15 * plan.speed
        sample = measured.sample
        if moving and steady and abs(phi - begin) > plan.settle and abs(end - phi) > 0.02:
            assert sample is not None
            motor = profile.motor_sign * sample.current * profile.torque_per_amp
            self.rows.append((phi, direction, motor))
        error = ref - phi
        self._integral = max(-1.0, min(1.0, self._integral + error / plan.rate_hz))
        torque = plan.kp * error + plan.kd * (ref_dot - phi_dot) + plan.ki * self._integral
        limit = profile.current_limit
        current = max(-limit, min(limit, profile.motor_sign * torque / profile.torque_per_amp))
        return Output(current=current)


def _sweep(
    device: Device,
    profile: DeviceProfile,
    plan: SweepPlan,
    low: float,
    high: float,
    clock: Clock,
) -> list[tuple[float, float, float]]:
    """Run the sweep on the controller's loop in the calling thread until it is done."""
    settings = ControlSettings(
        rate_hz=plan.rate_hz,
        velocity_cutoff_hz=30.0,
        acceleration_cutoff_hz=10.0,
        stale_sample_ms=plan.stale_ms,
        velocity_limit=min(profile.velocity_limit, 4.0 * plan.speed + 1.0),
        profile=profile,
    )
    try:
        wait_first_sample(device, clock, 2.0)
    except ControllerError as error:
        raise CalibrationError(str(error)) from None
    requests = LoopRequests()
    sweep = SweepUpdate(profile, plan, low, high)
    loop = ControlLoop(device, settings, supervisor_for(profile, settings), requests, clock)
    requests.clear_faults()  # explicit re-enable first: clear whatever the device has latched
    requests.trial = Trial("calibration", sweep, None)
    loop.start()
    try:
        while not sweep.done:
            loop.tick()
            if requests.faults or requests.estopped:
                fault = requests.faults[0] if requests.faults else "device e-stop"
                raise CalibrationError(f"sweep stopped: {fault}")
    finally:
        requests.trial = None
        loop.close()
    return sweep.rows


def _fit(
    rows: list[tuple[float, float, float]], profile: DeviceProfile, plan: SweepPlan
) -> CalibrationResult:
    if len(rows) < 200 or len({direction for _, direction, _ in rows}) < 2:
        raise CalibrationError(
            f"only {len(rows)} constant-velocity samples in "
            f"{len({d for _, d, _ in rows})} direction(s); need ≥ 200 in both"
        )
    data = np.asarray(rows)
    phi, direction, torque = data[:, 0], data[:, 1], data[:, 2]
    design = np.column_stack([np.sin(phi), np.cos(phi), direction])
    coefficients, *_ = np.linalg.lstsq(design, torque, rcond=None)
    a, b, friction = (float(x) for x in coefficients)
    residual = torque - design @ coefficients
    gravity = math.hypot(a, b)
    if gravity < plan.min_gravity:
        raise CalibrationError(
            f"the free link's gravity torque ({gravity:.3f} N·m) is below "
            f"{plan.min_gravity} N·m: the joint zero cannot be found; is the link attached?"
        )
    delta = math.atan2(-b, a)
    return CalibrationResult(
        joint_zero=profile.joint_zero + delta,
        zero_offset=delta,
        gear_friction=max(0.0, friction),
        gravity_torque=gravity,
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        samples=len(rows),
    )
