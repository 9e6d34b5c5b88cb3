"""The simulated knee as the firmware sees it: a :class:`~backend.model.knee.KneePlant` behind
the profile's encoder direction, joint zero and motor direction.

The simulated device and the firmware emulator both build their physics here from the same
:class:`~backend.hardware.profile.DeviceProfile`. The "true" joint zero and gear friction of the
emulated dummy may be set apart from the profile's, so calibration has something to find.
"""

from __future__ import annotations

from dataclasses import dataclass

from backend.hardware import native_knee
from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.native_knee import NativeKnee
from backend.hardware.profile import DeviceProfile
from backend.model.drive import Sinusoid, Trajectory, VirtualHand
from backend.model.knee import KneeConfig, KneePlant


@dataclass(frozen=True, slots=True)
class KneeTruth:
    """What the emulated dummy really is, where it may differ from its profile.

    Attributes:
        gear_friction: the true gear friction [N·m]; None = the profile's.
        joint_zero: the true encoder-angle offset of the anatomical zero [rad]; None = profile's.
        link_free: no leg strapped in: only the link (tiny leg, no passive knee, no hand), with
            ``link_gravity`` — the setup of ``crepitus calibrate``.
        link_gravity: m·g·l of the free link [N·m].
    """

    gear_friction: float | None = None
    joint_zero: float | None = None
    link_free: bool = False
    link_gravity: float = 0.6


def default_hand() -> VirtualHand:
    """A therapist flexing and extending between about 0.15 and 1.35 rad at 0.5 Hz."""
    return VirtualHand(reference=Sinusoid(amplitude=0.6, frequency=0.5, center=0.75))


class ProfiledKnee:
    """Adapts a :class:`KneePlant` to the firmware's view (signed, offset raw counts).

    ``step(current, dt)`` takes the motor current [A] in device direction; ``encoder_count``
    and ``motor_current`` are in device direction too.
    """

    def __init__(self, plant: KneePlant, profile: DeviceProfile, joint_zero: float) -> None:
        self.plant = plant
        self._motor_sign = profile.motor_sign
        self._encoder_sign = profile.encoder_sign
        self._counts_per_radian = plant.config.counts_per_radian
        self._zero_counts = joint_zero * self._counts_per_radian
        self._plant_step = plant.step

    def step(self, current_command_a: float, dt: float) -> None:
        self._plant_step(self._motor_sign * current_command_a, dt)

    @property
    def encoder_count(self) -> int:
        raw = self.plant.link_angle * self._counts_per_radian + self._zero_counts
        return self._encoder_sign * round(raw)

    @property
    def motor_current(self) -> float:
        return self._motor_sign * self.plant.motor_current


def build_plant(
    profile: DeviceProfile,
    drive: VirtualHand | Trajectory | None = None,
    truth: KneeTruth | None = None,
    substep_s: float = 0.00025,
    native: bool = True,
) -> ProfiledKnee | NativeKnee:
    """The simulated knee for ``profile``, stepped at ``substep_s`` [s]; ``drive`` defaults to
    :func:`default_hand`. ``native``: step it in C where :func:`native_knee.supports` it (the
    same numbers, to the bit, in a fraction of the time); False keeps the Python plant."""
    truth = truth or KneeTruth()
    friction = profile.gear_friction if truth.gear_friction is None else truth.gear_friction
    common = {
        "gear_friction": friction,
        "current_limit": profile.current_limit,
        "gear_ratio": profile.gear_ratio,
        "torque_constant": profile.torque_constant,
        "efficiency": profile.gear_efficiency,
        "encoder_counts_per_rev": profile.counts_per_rev,
        "max_step": substep_s,
    }
    if truth.link_free:
        config = KneeConfig(
            leg_inertia=1e-3,
            leg_damping=0.0,
            leg_stiffness=0.0,
            gravity_torque=truth.link_gravity,
            **common,  # type: ignore[arg-type]
        )
        plant = KneePlant(config, None, initial_angle=0.0)
    else:
        config = KneeConfig(**common)  # type: ignore[arg-type]
        plant = KneePlant(config, drive if drive is not None else default_hand())
    zero = profile.joint_zero if truth.joint_zero is None else truth.joint_zero
    if native and native_knee.supports(plant):
        return NativeKnee(plant, profile, zero, substep_s)
    return ProfiledKnee(plant, profile, zero)


def build_firmware(
    profile: DeviceProfile,
    drive: VirtualHand | Trajectory | None = None,
    truth: KneeTruth | None = None,
    substep_us: int = 250,
    native: bool = True,
) -> FirmwareBoard:
    """The C firmware (:class:`FirmwareBoard`) reporting the profile's constants, with the
    simulated knee stepped at its tick (``substep_us`` [µs]; the emulator uses 100, the
    firmware's 10 kHz default); ``native`` as :func:`build_plant`."""
    return FirmwareBoard(
        build_plant(profile, drive, truth, substep_us * 1e-6, native),
        device_id=profile.device_id,
        counts_per_rev=profile.counts_per_rev,
        gear_ratio=profile.gear_ratio,
        current_limit=profile.current_limit,
        watchdog_ms=profile.watchdog_ms,
        tick_hz=1_000_000 // substep_us,
    )
