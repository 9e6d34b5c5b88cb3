"""What the controller builds from a device profile: its actuator chain, its safety supervisor,
the limits render models are validated against, and the wait for the device's first sample.

Shared by the controller and the calibration sweep, which run the same loop.
"""

from __future__ import annotations

from backend.clock import NS_PER_S, Clock
from backend.control.errors import ControllerError
from backend.control.settings import ControlSettings
from backend.control.supervisor import SafetySupervisor
from backend.hardware.device import Device, Sample
from backend.hardware.profile import DeviceProfile
from backend.model.actuator import (
    ActuatorChain,
    GearFrictionCompensation,
    TorqueSaturation,
    TorqueToCurrent,
)
from backend.model.components import DeviceLimits


def wait_first_sample(device: Device, clock: Clock, timeout_s: float) -> Sample:
    """Poll ``device`` on ``clock`` until it has a sample; :class:`ControllerError` on timeout."""
    deadline = clock.monotonic_ns() + round(timeout_s * NS_PER_S)
    while True:
        sample = device.read_sample()
        if sample is not None:
            return sample
        now = clock.monotonic_ns()
        if now > deadline:
            raise ControllerError(f"no sample from the {device.kind} device within {timeout_s} s")
        clock.sleep_until(now + NS_PER_S // 1000)


def actuator_for(profile: DeviceProfile, torque_limit: float | None) -> ActuatorChain:
    """The profile's actuator chain; ``torque_limit`` [N·m] None = the profile's."""
    limit = torque_limit if torque_limit is not None else profile.torque_limit
    return ActuatorChain(
        compensation=GearFrictionCompensation(
            friction_torque=profile.gear_friction, gain=profile.compensation_gain
        ),
        saturation=TorqueSaturation(limit=limit),
        conversion=TorqueToCurrent(
            gear_ratio=profile.gear_ratio,
            torque_constant=profile.torque_constant,
            efficiency=profile.gear_efficiency,
        ),
    )


def supervisor_for(profile: DeviceProfile, s: ControlSettings) -> SafetySupervisor:
    """The limits of ``s``, each None taken from ``profile``; the stale limit while the device
    renders is the profile's ``render_watchdog_ms``."""
    return SafetySupervisor(
        current_limit=s.current_limit if s.current_limit is not None else profile.current_limit,
        joint_min=s.joint_min if s.joint_min is not None else profile.joint_min,
        joint_max=s.joint_max if s.joint_max is not None else profile.joint_max,
        velocity_limit=s.velocity_limit if s.velocity_limit is not None else profile.velocity_limit,
        stale_s=s.stale_sample_ms / 1000.0,
        render_stale_s=profile.render_watchdog_ms / 1000.0,
    )


def limits_for(profile: DeviceProfile) -> DeviceLimits:
    """What ``profile``'s dummy can deliver, to validate render models against: its torque
    limit [N·m], the compensation's share of it, its joint range [rad]; the current bandwidth
    and the physical damping keep :class:`DeviceLimits`' defaults (the profile has neither).
    A profile whose compensation would take all of its torque leaves (almost) nothing to present,
    so every model with a torque is refused."""
    limit = profile.torque_limit
    return DeviceLimits(
        torque_limit=limit,
        compensation_headroom=min(profile.compensation_gain * profile.gear_friction, 0.999 * limit),
        joint_min=profile.joint_min,
        joint_max=profile.joint_max,
    )
