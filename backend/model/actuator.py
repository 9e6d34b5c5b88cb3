"""The actuator side of the rendering: from the model's torque to a motor current command.

The pipeline the controller and the simulator both use is::

    presented torque T ──► joint torque −T ──► + gear-friction compensation
        ──► saturation ──► motor current (gear ratio, torque constant, efficiency)

Each stage is a small immutable component, configurable and pure (no clock, no I/O), so it can
be reused on the 1 kHz path and tested alone. Safe to share between threads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The paper's measured kinetic friction of the 1:86 reduction gear [N·m] (section 2).
PAPER_GEAR_FRICTION = 0.2
#: Maxon RE35 gearhead ratio of the paper's dummy (1:86).
PAPER_GEAR_RATIO = 86.0
#: Maxon RE35 torque constant for the common 24 V winding [N·m/A] (maxon datasheet, 30.2 mN·m/A).
RE35_TORQUE_CONSTANT = 0.0302


def _check(name: str, value: float, rule: str, ok: bool) -> None:
    if not (math.isfinite(value) and ok):
        raise ValueError(f"{name} must be {rule}, got {value!r}")


@dataclass(frozen=True, slots=True)
class GearFrictionCompensation:
    """Feed-forward cancellation of the reduction gear's kinetic (Coulomb) friction.

    τ_comp = gain · friction_torque · tanh(φ̇ / smoothing_velocity), in the direction of motion.

    Attributes:
        friction_torque: kinetic gear friction at the joint [N·m] (about 0.2 N·m in the paper).
        gain: fraction compensated, in [0, 1]. Below 1 leaves some physical friction, the damping
            that keeps the rendered k_r passive at the control period (b > k_r·T/2).
        smoothing_velocity: velocity [rad/s] over which the compensation fades in, so it is
            smooth through zero velocity instead of switching sign on encoder noise; > 0.
    """

    friction_torque: float = PAPER_GEAR_FRICTION
    gain: float = 0.8
    smoothing_velocity: float = 0.05

    def __post_init__(self) -> None:
        _check("friction_torque", self.friction_torque, "≥ 0 N·m", self.friction_torque >= 0)
        _check("gain", self.gain, "in [0, 1]", 0.0 <= self.gain <= 1.0)
        _check(
            "smoothing_velocity",
            self.smoothing_velocity,
            "> 0 rad/s",
            self.smoothing_velocity > 0,
        )

    def torque(self, velocity: float) -> float:
        """Compensation joint torque [N·m] for a joint velocity [rad/s]."""
        return self.gain * self.friction_torque * math.tanh(velocity / self.smoothing_velocity)


@dataclass(frozen=True, slots=True)
class TorqueSaturation:
    """Clamp a joint torque to ±limit [N·m] (limit > 0). NaN saturates to zero torque."""

    limit: float

    def __post_init__(self) -> None:
        _check("limit", self.limit, "> 0 N·m", self.limit > 0)

    def apply(self, torque: float) -> float:
        """The clamped joint torque [N·m]; NaN gives 0 (safe), ±inf the limit."""
        if torque != torque:  # NaN
            return 0.0
        limit = self.limit
        return limit if torque > limit else -limit if torque < -limit else torque


@dataclass(frozen=True, slots=True)
class TorqueToCurrent:
    """Convert a joint torque [N·m] to a motor current [A] through the gearhead.

    I = τ / (N · k_t · η).

    Attributes:
        gear_ratio: N, motor turns per joint turn (86 for the paper's dummy); > 0.
        torque_constant: k_t, motor torque per ampere [N·m/A]; > 0.
        efficiency: η, gearhead efficiency in (0, 1].
    """

    gear_ratio: float = PAPER_GEAR_RATIO
    torque_constant: float = RE35_TORQUE_CONSTANT
    efficiency: float = 0.72

    def __post_init__(self) -> None:
        _check("gear_ratio", self.gear_ratio, "> 0", self.gear_ratio > 0)
        _check("torque_constant", self.torque_constant, "> 0 N·m/A", self.torque_constant > 0)
        _check("efficiency", self.efficiency, "in (0, 1]", 0.0 < self.efficiency <= 1.0)

    @property
    def joint_torque_per_amp(self) -> float:
        """N · k_t · η [N·m/A]."""
        return self.gear_ratio * self.torque_constant * self.efficiency

    def current(self, joint_torque: float) -> float:
        """Motor current [A] that produces ``joint_torque`` [N·m] at the joint."""
        return joint_torque / self.joint_torque_per_amp

    def torque(self, current: float) -> float:
        """Joint torque [N·m] produced by a motor current [A]."""
        return current * self.joint_torque_per_amp


@dataclass(frozen=True, slots=True)
class ActuatorChain:
    """The whole actuator pipeline: −T + compensation → saturation → current.

    Attributes:
        compensation: gear-friction compensation.
        saturation: joint torque limit.
        conversion: joint torque to motor current.
    """

    compensation: GearFrictionCompensation = GearFrictionCompensation()
    saturation: TorqueSaturation = TorqueSaturation(limit=1.5)
    conversion: TorqueToCurrent = TorqueToCurrent()

    def joint_torque(self, presented_torque: float, velocity: float) -> float:
        """Saturated joint torque [N·m] for the model's presented T [N·m] at φ̇ [rad/s]."""
        return self.saturation.apply(-presented_torque + self.compensation.torque(velocity))

    def current(self, presented_torque: float, velocity: float) -> float:
        """Motor current command [A] for the model's presented T [N·m] at φ̇ [rad/s].

        Same as ``conversion.current(joint_torque(...))``, written out for the 1 kHz path.
        """
        comp = self.compensation
        torque = -presented_torque + comp.gain * comp.friction_torque * math.tanh(
            velocity / comp.smoothing_velocity
        )
        limit = self.saturation.limit
        if torque != torque:
            return 0.0
        torque = limit if torque > limit else -limit if torque < -limit else torque
        return torque / self.conversion.joint_torque_per_amp
