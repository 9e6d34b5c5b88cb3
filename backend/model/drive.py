"""What moves the knee in simulation: prescribed shaft motion, or a virtual therapist's hand.

Prescribed motions give the shaft's exact φ(t) [rad], φ̇(t) [rad/s] and φ̈(t) [rad/s²] for
checking the crepitus model against theory. The :class:`VirtualHand` is the simulated
therapist: it tracks a flexion/extension reference by impedance, so the crepitus torque
really disturbs the leg's motion, as in the paper's Figs. 6 and 9. All pure and immutable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Protocol

#: The therapist's grasp is taken this far from the knee axis, on the distal shank [m].
HAND_LEVER_ARM: Final = 0.35
#: Arm endpoint stiffness during slow movement [N/m]: the low end of the relaxed range
#: (Mussa-Ivaldi, Hogan and Bizzi 1985; Gomi and Kawato 1997 measured lower stiffness during
#: movement than in posture); the grasp and the wearer's calf tissue add compliance in series.
HAND_ENDPOINT_STIFFNESS: Final = 100.0
#: Arm endpoint viscosity during movement [N·s/m] (Tsuji et al. 1995: of the order of 10 N·s/m).
HAND_ENDPOINT_DAMPING: Final = 10.0
#: The hand's impedance about the knee: endpoint value × lever arm² (k·r², b·r²), rounded.
HAND_STIFFNESS: Final = 12.0  # 100 N/m × (0.35 m)² = 12.25 N·m/rad
HAND_DAMPING: Final = 1.2  # 10 N·s/m × (0.35 m)² = 1.23 N·m·s/rad


def _check(name: str, value: float, rule: str, ok: bool) -> None:
    if not (math.isfinite(value) and ok):
        raise ValueError(f"{name} must be {rule}, got {value!r}")


class Trajectory(Protocol):
    """A shaft or reference trajectory: angle, velocity, acceleration at time t [s]."""

    def kinematics(self, t: float) -> tuple[float, float, float]:
        """(φ [rad], φ̇ [rad/s], φ̈ [rad/s²]) at time t [s]."""
        ...


@dataclass(frozen=True, slots=True)
class ConstantVelocity:
    """φ(t) = start_angle + velocity·t; velocity in rad/s (either sign), start_angle in rad."""

    velocity: float = 1.0
    start_angle: float = 0.0

    def __post_init__(self) -> None:
        _check("velocity", self.velocity, "a finite number of rad/s", True)
        _check("start_angle", self.start_angle, "a finite number of rad", True)

    def kinematics(self, t: float) -> tuple[float, float, float]:
        return self.start_angle + self.velocity * t, self.velocity, 0.0


@dataclass(frozen=True, slots=True)
class Sinusoid:
    """φ(t) = center + amplitude·sin(2π·frequency·t); amplitude and center in rad, Hz > 0."""

    amplitude: float = 0.6
    frequency: float = 0.5
    center: float = 0.0

    def __post_init__(self) -> None:
        _check("amplitude", self.amplitude, "≥ 0 rad", self.amplitude >= 0)
        _check("frequency", self.frequency, "> 0 Hz", self.frequency > 0)
        _check("center", self.center, "a finite number of rad", True)

    def kinematics(self, t: float) -> tuple[float, float, float]:
        w = 2.0 * math.pi * self.frequency
        s = math.sin(w * t)
        return (
            self.center + self.amplitude * s,
            self.amplitude * w * math.cos(w * t),
            -self.amplitude * w * w * s,
        )


@dataclass(frozen=True, slots=True)
class VirtualHand:
    """A therapist's hand flexing and extending the lower leg by impedance tracking.

    τ_hand = clamp(stiffness·(q_ref − q) + damping·(q̇_ref − q̇), ±max_torque), applied to the
    leg. The reference defaults to a slow flexion/extension around 0.6 rad. The default
    impedance, 12 N·m/rad and 1.2 N·m·s/rad, is a relaxed arm's endpoint impedance during slow
    movement (about 100 N/m and 10 N·s/m) at a grasp 0.35 m from the knee; docs/model.md shows
    how the knee's velocity modulation depends on it.

    Attributes:
        reference: the intended motion of the leg.
        stiffness: hand/arm stiffness [N·m/rad], > 0.
        damping: hand/arm damping [N·m·s/rad], ≥ 0.
        max_torque: the most torque the hand applies about the knee [N·m], > 0.
    """

    reference: Trajectory = Sinusoid(amplitude=0.5, frequency=0.5, center=0.6)
    stiffness: float = HAND_STIFFNESS
    damping: float = HAND_DAMPING
    max_torque: float = 15.0

    def __post_init__(self) -> None:
        _check("stiffness", self.stiffness, "> 0 N·m/rad", self.stiffness > 0)
        _check("damping", self.damping, "≥ 0 N·m·s/rad", self.damping >= 0)
        _check("max_torque", self.max_torque, "> 0 N·m", self.max_torque > 0)

    def torque(self, t: float, angle: float, velocity: float) -> float:
        """Hand torque on the leg [N·m] at time t [s], leg angle [rad] and velocity [rad/s]."""
        q_ref, v_ref, _ = self.reference.kinematics(t)
        tau = self.stiffness * (q_ref - angle) + self.damping * (v_ref - velocity)
        limit = self.max_torque
        return limit if tau > limit else -limit if tau < -limit else tau
