"""The ``update`` step of the loop (read → update → write) and the updates it can run.

An :class:`Update` turns one tick's :class:`Measured` motion and the measured period into an
:class:`Output` (a current command plus what to record). The loop runs one at a time: a
render model stepped on the host (:class:`HostRender`), a trial the device renders
(:class:`DeviceRender`), or a calibration sweep (``backend.control.calibration.SweepUpdate``).
The loop, not the update, decides whether torque is allowed: it calls ``update`` only while no
fault or e-stop is latched and checks the command afterwards.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

from backend.hardware.device import Sample
from backend.model import render, stick_slip
from backend.model.actuator import ActuatorChain
from backend.model.params import StickSlipParams
from backend.model.render import RenderModel, RenderState


class Measured(NamedTuple):
    """One tick's measurement as the loop read it.

    Attributes:
        now: loop clock time [s]. t: device time of the latest sample [s].
        phi: φ [rad]. phi_dot: φ̇ [rad/s]. phi_ddot: φ̈ [rad/s²] (filtered estimates).
        new_sample: the device produced a sample since the previous tick.
        sample: the latest sample (None before the first).
    """

    now: float
    t: float
    phi: float
    phi_dot: float
    phi_ddot: float
    new_sample: bool
    sample: Sample | None


class Output(NamedTuple):
    """What an update asks the loop to command and record.

    Attributes:
        current: motor current setpoint [A], device direction.
        torque: the model's presented torque T [N·m].
        torque_commanded: the presented torque the (saturated) command delivers [N·m], same sign
            convention as ``torque``.
        theta: the model's θ [rad]. phase: 1 stick, 0 slip.
        saturated: the joint torque hit the saturation limit.
        torques: each component's torque T_i [N·m], in the render model's order (empty when
            the update renders no model on the host); Σ T_i = ``torque``.
    """

    current: float = 0.0
    torque: float = 0.0
    torque_commanded: float = 0.0
    theta: float = 0.0
    phase: int = 0
    saturated: bool = False
    torques: tuple[float, ...] = ()


_new_tuple = tuple.__new__
_STICK = stick_slip.Phase.STICK
_stick_slip_step = stick_slip.step
_tanh = math.tanh

#: Nothing commanded, nothing presented.
ZERO_OUTPUT = Output()


class Update(Protocol):
    """One controller law of the loop."""

    #: ``"host"`` if this update renders the model in the loop, ``"device"`` if the firmware does.
    renderer: str

    def update(self, measured: Measured, period: float) -> Output:
        """The command for this tick; ``period`` is the measured loop period [s]."""
        ...


class HostRender:
    """A render model stepped by the Python model in the loop (the reference renderer).

    T = Σ T_i comes from :func:`backend.model.render.step` with the measured period; the
    actuator chain turns it into a joint torque (−T + gear-friction compensation → saturation)
    and a motor current. θ and phase are those of the model's first stick-slip component
    (:func:`backend.model.render.theta_phase`); each component's torque is recorded too. The
    paper's crepitus-only model (:func:`backend.model.render.paper_params` not None) is stepped
    by :func:`backend.model.stick_slip.step` itself, as before render models: the same trace, bit
    for bit, at the same cost.

    Args:
        model: the trial's render model (immutable), validated by the controller.
        actuator: the actuator chain.
        motor_sign: the profile's motor direction (±1).

    :attr:`Output.torques` holds each component's torque, except for the paper's model (one
    torque, ``torque``), whose trace keeps the paper's columns.

    The model starts at rest (T = 0) at the motion of its first tick.
    """

    renderer = "host"

    def __init__(
        self,
        model: RenderModel,
        actuator: ActuatorChain,
        motor_sign: int,
    ) -> None:
        self.model = model
        self.actuator = actuator
        self.motor_sign = motor_sign
        self.limit = actuator.saturation.limit
        compensation = actuator.compensation
        self._friction = compensation.gain * compensation.friction_torque
        self._smoothing = compensation.smoothing_velocity
        self._per_amp = actuator.conversion.joint_torque_per_amp
        #: The paper's parameters when the model is its crepitus-only model: then the update
        #: steps :func:`stick_slip.step` itself (the same torque, without the model's wrapping).
        self.paper: StickSlipParams | None = render.paper_params(model)
        self.paper_state: stick_slip.StickSlipState | None = None
        self.state: RenderState | None = None
        self._theta_phase = render.theta_phase

    def update(self, measured: Measured, period: float) -> Output:
        _, _, phi, phi_dot, phi_ddot, _, _ = measured
        paper = self.paper
        torques: tuple[float, ...] = ()
        if paper is not None:
            plain = self.paper_state
            if plain is None:
                plain = stick_slip.initial_state(
                    phi if math.isfinite(phi) else 0.0, phi_dot if math.isfinite(phi_dot) else 0.0
                )
            plain, torque = _stick_slip_step(paper, plain, phi, phi_dot, phi_ddot, period)
            self.paper_state = plain
            # θ and the phase by index (a NamedTuple field is a slower lookup on this path)
            theta, phase = plain[0], 1 if plain[2] is _STICK else 0
        else:
            model = self.model
            state = self.state
            if state is None:
                state = render.initial_state(
                    model,
                    phi if math.isfinite(phi) else 0.0,
                    phi_dot if math.isfinite(phi_dot) else 0.0,
                )
            state, torque = render.step(model, state, phi, phi_dot, phi_ddot, period)
            self.state = state
            theta, phase = self._theta_phase(model, state)
            torques = state.torques
        # The actuator chain written out (ActuatorChain.joint_torque, then the conversion):
        # −T + gain·friction·tanh(φ̇/v_s) → ±limit (NaN → 0) → ÷ N·k_t·η, the same operations.
        compensation = self._friction * _tanh(phi_dot / self._smoothing)
        joint = -torque + compensation
        limit = self.limit
        if joint != joint:  # NaN
            joint = 0.0
        elif joint > limit:
            joint = limit
        elif joint < -limit:
            joint = -limit
        current = self.motor_sign * (joint / self._per_amp)
        # current, torque, torque_commanded, theta, phase, saturated, torques, built as the
        # tuple it is (the NamedTuple's constructor costs a microsecond a tick)
        return _new_tuple(
            Output,
            (current, torque, compensation - joint, theta, phase, abs(joint) >= limit, torques),
        )


class DeviceRender:
    """A trial the device renders: the loop only sends the heartbeat (zero current, enabled)
    and records the torque, phase and θ the device reports with each sample."""

    renderer = "device"

    def update(self, measured: Measured, period: float) -> Output:
        sample = measured.sample
        if sample is None or sample.torque is None:
            return ZERO_OUTPUT
        phase = sample.phase if sample.phase is not None else 0
        return Output(0.0, sample.torque, sample.torque, sample.theta or 0.0, phase, False)
