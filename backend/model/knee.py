"""The simulated patient dummy: a relaxed lower leg, cuffs, the dummy link, motor and encoder.

This is the physics behind the embedded default device. It is pure (no clock, no I/O): the
caller passes the period. :class:`KneePlant` is mutable and not thread-safe; one owner steps it.

Bodies (joint side of the 1:86 gearhead, angles in rad from the joint zero, + = flexion):

* the **leg**: inertia ``leg_inertia`` (≈ 0.3 kg·m² for a relaxed lower leg and foot) with
  passive knee damping and stiffness about ``rest_angle``, and optional gravity
  −``gravity_torque``·sin(q);
* the **link**: the dummy's output link with the motor rotor reflected through the gear
  (N²·J_rotor ≈ 86² × 7.9e-6 ≈ 0.058 kg·m²), kinetic gear friction ``gear_friction`` (smoothed
  over ``gear_friction_velocity``) and the motor torque N·k_t·η·i;
* optional **cuff compliance** (spring-damper) between leg and link; without it they are rigid;
* the motor's **current loop** as a first-order lag of bandwidth ``current_bandwidth_hz`` and a
  current limit;
* the **encoder**: ``encoder_counts_per_rev`` counts per motor revolution, × ``gear_ratio`` per
  joint revolution, quantizing the link angle.

The leg is moved either by a :class:`~backend.model.drive.VirtualHand` or, in the
prescribed-motion mode, follows a :class:`~backend.model.drive.Trajectory` exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from backend.model.actuator import PAPER_GEAR_FRICTION, PAPER_GEAR_RATIO, RE35_TORQUE_CONSTANT
from backend.model.drive import Trajectory, VirtualHand

# What a rigid-cuff substep needs, gathered once per period (see KneePlant._rigid_constants).
_RigidConstants = tuple[
    float, float, float, float, float, float, float, float,
    Callable[[float], tuple[float, float, float]] | None, float, float, float,
]  # fmt: skip


@dataclass(frozen=True, slots=True)
class KneeConfig:
    """Physical constants of the simulated dummy and its wearer. All validated on construction.

    Attributes:
        leg_inertia: lower leg and foot about the knee [kg·m²], > 0.
        leg_damping: passive knee damping [N·m·s/rad], ≥ 0.
        leg_stiffness: passive knee stiffness about ``rest_angle`` [N·m/rad], ≥ 0.
        rest_angle: knee angle the passive stiffness pulls to [rad].
        gravity_torque: m·g·l of the lower leg [N·m]; 0 turns gravity off.
        link_inertia: dummy link plus reflected rotor inertia [kg·m²], > 0.
        cuff_stiffness: cuff spring between leg and link [N·m/rad]; None = rigid cuffs.
        cuff_damping: cuff damping [N·m·s/rad], ≥ 0 (used with a cuff spring).
        gear_friction: kinetic friction of the reduction gear at the joint [N·m], ≥ 0.
        gear_friction_velocity: velocity over which gear friction builds up [rad/s], > 0.
        current_bandwidth_hz: current-loop bandwidth [Hz], > 0.
        current_limit: amplifier current limit [A], > 0.
        gear_ratio: N, motor turns per joint turn, > 0.
        torque_constant: k_t [N·m/A], > 0.
        efficiency: gearhead efficiency η in (0, 1].
        encoder_counts_per_rev: counts per motor revolution (after quadrature), ≥ 1.
        max_step: longest internal integration step [s], > 0; longer periods are subdivided.
    """

    leg_inertia: float = 0.3
    leg_damping: float = 0.3
    leg_stiffness: float = 1.0
    rest_angle: float = 0.6
    gravity_torque: float = 0.0
    link_inertia: float = 0.065
    cuff_stiffness: float | None = None
    cuff_damping: float = 2.0
    gear_friction: float = PAPER_GEAR_FRICTION
    gear_friction_velocity: float = 0.01
    current_bandwidth_hz: float = 1000.0
    current_limit: float = 3.0
    gear_ratio: float = PAPER_GEAR_RATIO
    torque_constant: float = RE35_TORQUE_CONSTANT
    efficiency: float = 0.72
    encoder_counts_per_rev: int = 2000
    max_step: float = 0.001

    def __post_init__(self) -> None:
        rules: list[tuple[str, float, str, bool]] = [
            ("leg_inertia", self.leg_inertia, "> 0 kg·m²", self.leg_inertia > 0),
            ("leg_damping", self.leg_damping, "≥ 0 N·m·s/rad", self.leg_damping >= 0),
            ("leg_stiffness", self.leg_stiffness, "≥ 0 N·m/rad", self.leg_stiffness >= 0),
            ("rest_angle", self.rest_angle, "finite rad", True),
            ("gravity_torque", self.gravity_torque, "≥ 0 N·m", self.gravity_torque >= 0),
            ("link_inertia", self.link_inertia, "> 0 kg·m²", self.link_inertia > 0),
            ("cuff_damping", self.cuff_damping, "≥ 0 N·m·s/rad", self.cuff_damping >= 0),
            ("gear_friction", self.gear_friction, "≥ 0 N·m", self.gear_friction >= 0),
            (
                "gear_friction_velocity",
                self.gear_friction_velocity,
                "> 0 rad/s",
                self.gear_friction_velocity > 0,
            ),
            (
                "current_bandwidth_hz",
                self.current_bandwidth_hz,
                "> 0 Hz",
                self.current_bandwidth_hz > 0,
            ),
            ("current_limit", self.current_limit, "> 0 A", self.current_limit > 0),
            ("gear_ratio", self.gear_ratio, "> 0", self.gear_ratio > 0),
            ("torque_constant", self.torque_constant, "> 0 N·m/A", self.torque_constant > 0),
            ("efficiency", self.efficiency, "in (0, 1]", 0 < self.efficiency <= 1),
            ("max_step", self.max_step, "> 0 s", self.max_step > 0),
        ]
        if self.cuff_stiffness is not None:
            rules.append(
                ("cuff_stiffness", self.cuff_stiffness, "> 0 N·m/rad", self.cuff_stiffness > 0)
            )
        for name, value, rule, ok in rules:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"KneeConfig.{name} must be a number ({rule}), got {value!r}")
            if not (math.isfinite(value) and ok):
                raise ValueError(f"KneeConfig.{name} must be {rule}, got {value!r}")
        if isinstance(self.encoder_counts_per_rev, bool) or not isinstance(
            self.encoder_counts_per_rev, int
        ) or self.encoder_counts_per_rev < 1:
            raise ValueError(
                "KneeConfig.encoder_counts_per_rev must be an integer ≥ 1, "
                f"got {self.encoder_counts_per_rev!r}"
            )

    @property
    def counts_per_radian(self) -> float:
        """Encoder counts per joint radian: counts/rev × N / 2π."""
        return self.encoder_counts_per_rev * self.gear_ratio / (2.0 * math.pi)

    @property
    def joint_torque_per_amp(self) -> float:
        """N·k_t·η [N·m/A]."""
        return self.gear_ratio * self.torque_constant * self.efficiency


class KneePlant:
    """The dummy and its wearer, stepped by :meth:`step`. Not thread-safe.

    Args:
        config: the physical constants.
        drive: a :class:`VirtualHand` moving the leg, or a trajectory the link follows exactly
            (prescribed-motion mode), or None for a leg left alone.
        initial_angle: starting knee angle [rad]; defaults to the drive's start or the rest angle.
    """

    def __init__(
        self,
        config: KneeConfig | None = None,
        drive: VirtualHand | Trajectory | None = None,
        initial_angle: float | None = None,
    ) -> None:
        self.config = config if config is not None else KneeConfig()
        self.drive = drive
        self._hand: VirtualHand | None = None
        self._prescribed: Trajectory | None = None
        if isinstance(drive, VirtualHand):
            self._hand = drive
        elif drive is not None:
            self._prescribed = drive
        if initial_angle is None:
            if self._hand is not None:
                initial_angle = self._hand.reference.kinematics(0.0)[0]
            elif self._prescribed is not None:
                initial_angle = self._prescribed.kinematics(0.0)[0]
            else:
                initial_angle = self.config.rest_angle
        self._last_dt = math.nan
        self._substeps = 1
        self._h = self._blend = 0.0
        # The constants of the hot path, once (the config and the drive are immutable).
        self._limit = self.config.current_limit
        self._rigid = self._rigid_constants()
        self.time = 0.0
        self.leg_angle = initial_angle
        self.leg_velocity = 0.0
        self.link_angle = initial_angle
        self.link_velocity = 0.0
        self.link_acceleration = 0.0
        self.motor_current = 0.0
        self.hand_torque = 0.0
        if self._prescribed is not None:
            self.link_angle, self.link_velocity, self.link_acceleration = (
                self._prescribed.kinematics(0.0)
            )
            self.leg_angle, self.leg_velocity = self.link_angle, self.link_velocity

    @property
    def encoder_count(self) -> int:
        """The quantized link angle in encoder counts (joint zero = 0 counts)."""
        return round(self.link_angle * self.config.counts_per_radian)

    @property
    def motor_torque(self) -> float:
        """Joint torque from the motor's actual current [N·m]."""
        return self.motor_current * self.config.joint_torque_per_amp

    def step(self, current_command: float, dt: float) -> None:
        """Advance by ``dt`` [s] with the current setpoint ``current_command`` [A].

        A NaN setpoint is treated as zero current (the amplifier disables).
        """
        if dt != self._last_dt:  # also for a NaN dt, which then fails the check
            self._prepare(dt)
        if current_command != current_command:
            current_command = 0.0
        limit = self._limit
        command = limit if current_command > limit else max(current_command, -limit)
        blend = self._blend
        prescribed = self._prescribed
        if prescribed is not None:
            for _ in range(self._substeps):
                self.motor_current += (command - self.motor_current) * blend
                self._follow(prescribed, self.time + self._h)
        elif self.config.cuff_stiffness is None:
            self._step_rigid(command, blend)
        else:
            for _ in range(self._substeps):
                self.motor_current += (command - self.motor_current) * blend
                self._integrate_cuffed(self._h)

    def substep_constants(self, dt: float) -> tuple[int, float, float]:
        """How a period ``dt`` [s] is integrated: (substeps, substep h [s], current-loop blend
        per substep, the exact first-order lag).

        Raises:
            ValueError: ``dt`` is not a finite period > 0 s.
        """
        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt must be a finite period > 0 s, got {dt!r}")
        cfg = self.config
        substeps = max(1, math.ceil(dt / cfg.max_step - 1e-9))
        h = dt / substeps
        return substeps, h, 1.0 - math.exp(-2.0 * math.pi * cfg.current_bandwidth_hz * h)

    def _prepare(self, dt: float) -> None:
        """Substeps and current-loop blend for the period ``dt`` [s] (kept until it changes)."""
        substeps, h, blend = self.substep_constants(dt)
        self._last_dt, self._substeps, self._h, self._blend = dt, substeps, h, blend

    def _follow(self, prescribed: Trajectory, t_next: float) -> None:
        self.link_angle, self.link_velocity, self.link_acceleration = prescribed.kinematics(t_next)
        self.leg_angle, self.leg_velocity = self.link_angle, self.link_velocity
        self.time = t_next

    def _rigid_constants(self) -> _RigidConstants:
        cfg = self.config
        hand = self._hand
        return (
            cfg.joint_torque_per_amp,
            cfg.leg_damping,
            cfg.leg_stiffness,
            cfg.rest_angle,
            cfg.gravity_torque,
            cfg.gear_friction,
            cfg.gear_friction_velocity,
            cfg.leg_inertia + cfg.link_inertia,
            hand.reference.kinematics if hand is not None else None,
            hand.stiffness if hand is not None else 0.0,
            hand.damping if hand is not None else 0.0,
            hand.max_torque if hand is not None else 0.0,
        )

    def _step_rigid(self, command: float, blend: float) -> None:
        """The substeps of rigid cuffs (leg and link one body), with the state in locals: this
        runs at the simulated device's tick rate."""
        h = self._h
        (
            per_amp, damping, stiffness, rest, gravity, f0, v_s, inertia,
            kinematics, hand_k, hand_b, hand_max,
        ) = self._rigid  # fmt: skip
        t, q, v, current = self.time, self.leg_angle, self.leg_velocity, self.motor_current
        hand_torque = self.hand_torque
        v_new = v
        for _ in range(self._substeps):
            current += (command - current) * blend
            motor = current * per_amp
            passive = -damping * v - stiffness * (q - rest)
            if gravity:
                passive -= gravity * math.sin(q)
            if kinematics is not None:
                # VirtualHand.torque, inlined (the same expression).
                q_ref, v_ref, _ = kinematics(t)
                tau = hand_k * (q_ref - q) + hand_b * (v_ref - v)
                hand_torque = hand_max if tau > hand_max else -hand_max if tau < -hand_max else tau
            else:
                hand_torque = 0.0
            # Gear friction F(v) = F0·tanh(v/v_s), linearized implicitly so any step is stable.
            th = math.tanh(v / v_s)
            slope = f0 * (1.0 - th * th) / v_s
            force = hand_torque + passive + motor - f0 * th + slope * v
            v_new = (v + h * force / inertia) / (1.0 + h * slope / inertia)
            self.link_acceleration = (v_new - v) / h
            q = q + h * v_new
            v = v_new
            t = t + h
        self.time, self.motor_current, self.hand_torque = t, current, hand_torque
        self.leg_velocity = self.link_velocity = v
        self.leg_angle = self.link_angle = q

    def _integrate_cuffed(self, h: float) -> None:
        cfg = self.config
        motor = self.motor_current * cfg.joint_torque_per_amp
        leg_q = self.leg_angle
        leg_v = self.leg_velocity
        passive = -cfg.leg_damping * leg_v - cfg.leg_stiffness * (leg_q - cfg.rest_angle)
        if cfg.gravity_torque:
            passive -= cfg.gravity_torque * math.sin(leg_q)
        hand = self._hand.torque(self.time, leg_q, leg_v) if self._hand is not None else 0.0
        self.hand_torque = hand
        f0 = cfg.gear_friction
        v_s = cfg.gear_friction_velocity
        assert cfg.cuff_stiffness is not None
        link_q = self.link_angle
        link_v = self.link_velocity
        cuff = cfg.cuff_stiffness * (leg_q - link_q) + cfg.cuff_damping * (leg_v - link_v)
        leg_v_new = leg_v + h * (hand + passive - cuff) / cfg.leg_inertia
        th = math.tanh(link_v / v_s)
        slope = f0 * (1.0 - th * th) / v_s
        force = cuff + motor - f0 * th + slope * link_v
        link_v_new = (link_v + h * force / cfg.link_inertia) / (
            1.0 + h * slope / cfg.link_inertia
        )
        self.link_acceleration = (link_v_new - link_v) / h
        self.leg_velocity = leg_v_new
        self.link_velocity = link_v_new
        self.leg_angle = leg_q + h * leg_v_new
        self.link_angle = link_q + h * link_v_new
        self.time = self.time + h
