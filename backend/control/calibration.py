"""Calibration of the joint zero and the gear friction by slow constant-velocity sweeps.

With the link free (no leg strapped in), a position controller drives the link up and down the
allowed range at a constant speed. At constant velocity the motor torque balances the gear
friction (sign of the motion) and the link's gravity (zero where the link hangs straight,
the joint zero)::

    τ_motor(φ_m, φ̇) = F·sign(φ̇) + G·sin(φ_m − δ)

where φ_m is the angle under the current profile and δ the zero error. Linear least squares in
(sin φ_m, cos φ_m, sign φ̇) gives F (the gear friction, N·m), G and δ = atan2(−b, a); the new
joint zero is the profile's plus δ. Runs its own fixed-rate loop (no crepitus model); the device
watchdog, the current limit, the angle range and stale-sample checks all stay in force.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from backend.control.scheduler import DeadlineScheduler
from backend.control.supervisor import SafetySupervisor
from backend.hardware.device import Command, Device, Sample
from backend.hardware.profile import DeviceProfile
from backend.hardware.realtime import realtime_section
from backend.model.estimator import MotionEstimator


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
    device: Device, profile: DeviceProfile, plan: SweepPlan | None = None
) -> CalibrationResult:
    """Run the sweeps on an opened ``device`` and fit zero and friction.

    Raises :class:`CalibrationError` if a safety check trips or the data are insufficient.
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
    supervisor = SafetySupervisor(
        current_limit=profile.current_limit,
        joint_min=profile.joint_min,
        joint_max=profile.joint_max,
        velocity_limit=min(profile.velocity_limit, 4.0 * plan.speed + 1.0),
        stale_s=plan.stale_ms / 1000.0,
    )
    with realtime_section(plan.realtime_priority):
        rows = _sweep(device, profile, plan, low, high, supervisor)
    return _fit(rows, profile, plan)


def _sweep(
    device: Device,
    profile: DeviceProfile,
    plan: SweepPlan,
    low: float,
    high: float,
    supervisor: SafetySupervisor,
) -> list[tuple[float, float, float]]:
    first = _wait_first_sample(device)
    estimator = MotionEstimator(30.0, 10.0)
    scheduler = DeadlineScheduler(1.0 / plan.rate_hz)
    torque_per_amp = profile.torque_per_amp
    rows: list[tuple[float, float, float]] = []  # (φ_m, direction, motor joint torque)
    seq = 0
    integral = 0.0
    last_seq = -1
    last_us = first.device_time_us
    phi = first.joint_angle
    phi_dot = 0.0
    last_current = 0.0

    def send(current: float, enable: bool) -> None:
        nonlocal seq
        seq += 1
        device.write_command(Command(seq, current, enable, estop=False, sample_seq=0))

    # Explicit re-enable first: clear whatever the device has latched.
    send(0.0, False)
    device.write_command(Command(seq + 1, 0.0, False, False, clear_faults=True))
    seq += 1
    scheduler.start()
    try:
        for begin, end in _segments(phi, low, high, plan.sweeps):
            direction = 1.0 if end > begin else -1.0
            duration = abs(end - begin) / plan.speed
            # The sweep's own clock: it advances by at most two periods a tick, so a host stall
            # pauses the reference instead of making it jump ahead (a jump on the free link's
            # small inertia would spike the velocity past its limit).
            elapsed = 0.0
            last_now = time.monotonic()
            while True:
                tick = scheduler.wait()
                elapsed += min(tick.now - last_now, 2.0 / plan.rate_hz)
                last_now = tick.now
                if elapsed > duration + 0.3:
                    break
                sample = device.read_sample()
                fault = supervisor.check_sample(sample, tick.now)
                if fault is None and sample is not None and sample.faults:
                    fault = supervisor.check_device(sample.faults) or "device e-stop"
                if fault is not None or sample is None:
                    raise CalibrationError(f"sweep stopped: {fault}")
                if sample.seq != last_seq:
                    dt = (sample.device_time_us - last_us) * 1e-6
                    last_us, last_seq = sample.device_time_us, sample.seq
                    estimate = estimator.update(sample.joint_angle, dt)
                    phi, phi_dot = sample.joint_angle, estimate.velocity
                    progress = min(elapsed, duration)
                    ref = begin + direction * plan.speed * progress
                    moving = elapsed < duration
                    ref_dot = direction * plan.speed if moving else 0.0
                    steady = abs(phi_dot - ref_dot) < 0.15 * plan.speed
                    if (
                        moving
                        and steady
                        and abs(phi - begin) > plan.settle
                        and (abs(end - phi) > 0.02)
                    ):
                        motor = profile.motor_sign * sample.current * torque_per_amp
                        rows.append((phi, direction, motor))
                    fault = supervisor.check_motion(phi, phi_dot, 0.0)
                    if fault is not None:
                        raise CalibrationError(f"sweep stopped: {fault}")
                    error = ref - phi
                    integral = max(-1.0, min(1.0, integral + error / plan.rate_hz))
                    torque = plan.kp * error + plan.kd * (ref_dot - phi_dot) + plan.ki * integral
                    current = profile.motor_sign * torque / torque_per_amp
                    limit = profile.current_limit
                    last_current = max(-limit, min(limit, current))
                    send(last_current, True)
                else:
                    send(last_current, True)  # no new sample: repeat (heartbeat)
    finally:
        send(0.0, False)
    return rows


def _wait_first_sample(device: Device, timeout_s: float = 2.0) -> Sample:
    deadline = time.monotonic() + timeout_s
    while True:
        sample = device.read_sample()
        if sample is not None:
            return sample
        if time.monotonic() > deadline:
            raise CalibrationError(f"no sample from the device within {timeout_s} s")
        time.sleep(0.001)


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
