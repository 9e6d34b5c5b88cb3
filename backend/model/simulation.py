"""Offline runs of the crepitus rendering: prescribed shaft motion, or the whole simulated dummy.

* **Prescribed motion** (:class:`~backend.model.drive.ConstantVelocity`,
  :class:`~backend.model.drive.Sinusoid`): the shaft follows the trajectory exactly and the model
  is fed the true φ, φ̇, φ̈, for checking against the closed form.
* **Virtual hand** (:class:`~backend.model.drive.VirtualHand`): the full loop the dummy runs —
  encoder → motion estimate → stick-slip model → actuator chain → motor current → knee physics.

The rendering is either the paper's crepitus (:class:`StickSlipParams`, exact in-step phase
events) or a :class:`~backend.model.render.RenderModel` of symptom components, whose trace adds
one torque column per component (``torque_<name>``) and whose phase events are taken at the
samples where the first stick-slip component's phase changes.

Pure: simulated time only, no clock, no I/O. Each call builds its own state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from backend.model import render, stick_slip
from backend.model.actuator import ActuatorChain
from backend.model.drive import Trajectory, VirtualHand
from backend.model.estimator import MotionEstimator
from backend.model.knee import KneeConfig, KneePlant
from backend.model.params import StickSlipParams
from backend.model.render import RenderModel

#: The trace columns, in order (see docs/interfaces.md).
TRACE_COLUMNS = ("t", "phi", "phi_dot", "theta", "torque", "phase", "command", "hand_torque")


@dataclass(frozen=True)
class Trace:
    """A simulated trace at the control rate.

    ``columns`` maps each name of :data:`TRACE_COLUMNS` (then of ``component_columns``, the
    per-component torques of a render model [N·m]) to an array: t [s], φ [rad],
    φ̇ [rad/s], θ [rad], presented torque T [N·m], phase (1 stick, 0 slip), motor current
    command [A], hand torque on the leg [N·m] (0 in prescribed mode). ``events`` holds every
    phase change as (time [s], phase) with its exact in-step instant.
    """

    columns: dict[str, npt.NDArray[np.float64]]
    events: tuple[tuple[float, stick_slip.Phase], ...]
    component_columns: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.columns["t"])


def simulate(
    params: StickSlipParams | RenderModel,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float = 0.001,
    knee: KneeConfig | None = None,
    actuator: ActuatorChain | None = None,
    estimator: MotionEstimator | None = None,
) -> Trace:
    """Run the rendering for ``duration`` [s] at control period ``dt`` [s].

    Args:
        params: the crepitus parameters, or a render model.
        drive: prescribed shaft motion, or a virtual hand moving the simulated knee.
        duration: simulated time [s], > 0.
        dt: control period [s], > 0.
        knee: the simulated dummy's physics (hand mode only).
        actuator: the compensation/saturation/current chain.
        estimator: velocity/acceleration estimator for the encoder (hand mode only).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if dt > duration:
        raise ValueError(f"dt ({dt} s) must not exceed duration ({duration} s)")
    chain = actuator if actuator is not None else ActuatorChain()
    if isinstance(params, RenderModel):
        return _simulate_model(params, drive, duration, dt, knee, chain, estimator)
    n = round(duration / dt)
    out: dict[str, list[float]] = {name: [0.0] * (n + 1) for name in TRACE_COLUMNS}
    if isinstance(drive, VirtualHand):
        est = estimator if estimator is not None else MotionEstimator()
        events = _simulate_hand(params, KneePlant(knee, drive), n, dt, chain, est, out)
    else:
        events = _simulate_prescribed(params, drive, n, dt, chain, out)
    return Trace({name: np.asarray(values) for name, values in out.items()}, tuple(events))


def _simulate_hand(
    params: StickSlipParams,
    plant: KneePlant,
    n: int,
    dt: float,
    chain: ActuatorChain,
    estimator: MotionEstimator,
    out: dict[str, list[float]],
) -> list[tuple[float, stick_slip.Phase]]:
    """The full loop over ``n`` periods of ``dt`` [s], rows into ``out``; returns the events."""
    events: list[tuple[float, stick_slip.Phase]] = []
    step_events = stick_slip.step_with_events
    counts_per_radian = plant.config.counts_per_radian
    phi = round(plant.link_angle * counts_per_radian) / counts_per_radian
    estimator.reset(phi)
    state = stick_slip.initial_state(phi, 0.0)
    _record(out, 0, 0.0, phi, 0.0, state, 0.0, 0.0, 0.0)
    command = 0.0
    current = chain.current
    plant_step = plant.step
    update = estimator.update
    col_t, col_phi, col_v = out["t"], out["phi"], out["phi_dot"]
    col_theta, col_torque, col_phase = out["theta"], out["torque"], out["phase"]
    col_command, col_hand = out["command"], out["hand_torque"]
    for i in range(1, n + 1):
        plant_step(command, dt)
        phi = round(plant.link_angle * counts_per_radian) / counts_per_radian
        velocity, acceleration = update(phi, dt)
        state, torque, new_events = step_events(params, state, phi, velocity, acceleration, dt)
        if new_events:
            t0 = (i - 1) * dt
            events.extend((t0 + e.offset, e.phase) for e in new_events)
        command = current(torque, velocity)
        col_t[i] = i * dt
        col_phi[i] = phi
        col_v[i] = velocity
        col_theta[i] = state.theta
        col_torque[i] = torque
        col_phase[i] = state.phase
        col_command[i] = command
        col_hand[i] = plant.hand_torque
    return events


def _simulate_prescribed(
    params: StickSlipParams,
    drive: Trajectory,
    n: int,
    dt: float,
    chain: ActuatorChain,
    out: dict[str, list[float]],
) -> list[tuple[float, stick_slip.Phase]]:
    """The model fed the true motion over ``n`` periods, rows into ``out``; returns the events."""
    events: list[tuple[float, stick_slip.Phase]] = []
    phi, velocity, acceleration = drive.kinematics(0.0)
    state = stick_slip.initial_state(phi, velocity)
    torque = 0.0
    for i in range(n + 1):
        if i:
            phi, velocity, acceleration = drive.kinematics(i * dt)
            state, torque, new_events = stick_slip.step_with_events(
                params, state, phi, velocity, acceleration, dt
            )
            if new_events:
                t0 = (i - 1) * dt
                events.extend((t0 + e.offset, e.phase) for e in new_events)
        command = chain.current(torque, velocity)
        _record(out, i, i * dt, phi, velocity, state, torque, command, 0.0)
    return events


def _simulate_model(
    model: RenderModel,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float,
    knee: KneeConfig | None,
    chain: ActuatorChain,
    estimator: MotionEstimator | None,
) -> Trace:
    n = round(duration / dt)
    names = TRACE_COLUMNS + model.columns
    out: dict[str, list[float]] = {name: [0.0] * (n + 1) for name in names}
    parts = [out[column] for column in model.columns]
    events: list[tuple[float, stick_slip.Phase]] = []
    model_step = render.step
    plant: KneePlant | None = None
    trajectory: Trajectory | None = None
    counts_per_radian = 1.0
    est = estimator if estimator is not None else MotionEstimator()
    if isinstance(drive, VirtualHand):
        plant = KneePlant(knee, drive)
        counts_per_radian = plant.config.counts_per_radian
        phi = round(plant.link_angle * counts_per_radian) / counts_per_radian
        est.reset(phi)
        velocity = 0.0
    else:
        trajectory = drive
        phi, velocity, _ = trajectory.kinematics(0.0)
    state = render.initial_state(model, phi, velocity)
    theta, phase = render.theta_phase(model, state)
    torque = 0.0
    command = 0.0 if plant is not None else chain.current(0.0, velocity)
    _record_values(out, 0, 0.0, phi, velocity, theta, 0.0, phase, command, 0.0)
    for i in range(1, n + 1):
        if trajectory is None:
            assert plant is not None
            plant.step(command, dt)
            phi = round(plant.link_angle * counts_per_radian) / counts_per_radian
            velocity, acceleration = est.update(phi, dt)
        else:
            phi, velocity, acceleration = trajectory.kinematics(i * dt)
        state, torque = model_step(model, state, phi, velocity, acceleration, dt)
        previous = phase
        theta, phase = render.theta_phase(model, state)
        if phase != previous:
            events.append((i * dt, stick_slip.Phase(phase)))
        command = chain.current(torque, velocity)
        hand = plant.hand_torque if plant is not None else 0.0
        _record_values(out, i, i * dt, phi, velocity, theta, torque, phase, command, hand)
        for column, value in zip(parts, state.torques, strict=True):
            column[i] = value
    return Trace(
        {name: np.asarray(values) for name, values in out.items()}, tuple(events), model.columns
    )


def _record_values(
    out: dict[str, list[float]],
    i: int,
    t: float,
    phi: float,
    velocity: float,
    theta: float,
    torque: float,
    phase: int,
    command: float,
    hand: float,
) -> None:
    out["t"][i] = t
    out["phi"][i] = phi
    out["phi_dot"][i] = velocity
    out["theta"][i] = theta
    out["torque"][i] = torque
    out["phase"][i] = phase
    out["command"][i] = command
    out["hand_torque"][i] = hand


def _record(
    out: dict[str, list[float]],
    i: int,
    t: float,
    phi: float,
    velocity: float,
    state: stick_slip.StickSlipState,
    torque: float,
    command: float,
    hand: float,
) -> None:
    _record_values(
        out, i, t, phi, velocity, state.theta, torque, int(state.phase), command, hand
    )
