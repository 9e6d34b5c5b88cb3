"""The C core's float32 stick-slip model stepped from Python (``firmware/core/model.c``).

:class:`CModel` steps the model alone, in batches, keeping its state between them (parity and
closed-form tests, benchmarks); :func:`simulate_firmware` is ``crepitus simulate --renderer
firmware``: the trace of :func:`backend.model.simulation.simulate` with this model rendering.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from backend.hardware.firmware_lib import EventOut, ModelParams, ModelState, library
from backend.model.actuator import ActuatorChain
from backend.model.drive import Trajectory, VirtualHand
from backend.model.estimator import MotionEstimator
from backend.model.knee import KneePlant
from backend.model.params import StickSlipParams
from backend.model.simulation import TRACE_COLUMNS, Trace
from backend.model.stick_slip import Phase

#: Events the C model records per step (``CR_MAX_EVENTS``).
CR_MAX_EVENTS: Final = 8


def model_params(params: StickSlipParams) -> ModelParams:
    """The C layout of ``params`` (float32)."""
    return ModelParams(
        params.inertia, params.rotary_stiffness, params.kinetic_torque, params.max_static_torque
    )


@dataclass(frozen=True)
class ModelRun:
    """The float32 model's outputs over a batch: T [N·m], phase (1 stick), θ [rad], events."""

    torque: npt.NDArray[np.float32]
    phase: npt.NDArray[np.uint8]
    theta: npt.NDArray[np.float32]
    #: (step index, offset [s] into the step, phase entered), at most ``events_cap``.
    events: list[tuple[int, float, int]]
    event_total: int


class CModel:
    """The C core's stick-slip model stepped from Python, keeping its state between batches."""

    def __init__(self, params: StickSlipParams, phi: float = 0.0, phi_dot: float = 0.0) -> None:
        self._lib = library()
        self.params = model_params(params)
        self.state = ModelState(0.0, phi_dot, phi, phi_dot, 1, 0, 0.0, phi, 0.0, 0.0, 0.0, 0.0)

    def run(
        self,
        phi: npt.ArrayLike,
        phi_dot: npt.ArrayLike,
        phi_ddot: npt.ArrayLike,
        dt: float,
        events_cap: int = 100_000,
    ) -> ModelRun:
        """Step once per sample of the shaft's φ [rad], φ̇ [rad/s], φ̈ [rad/s²], period dt [s]."""
        a, b, c = float32_inputs(phi, phi_dot, phi_ddot)
        n = len(a)
        torque = np.zeros(n, dtype=np.float32)
        phase = np.zeros(n, dtype=np.uint8)
        theta = np.zeros(n, dtype=np.float32)
        events = (EventOut * max(1, events_cap))()
        total = ctypes.c_uint32(0)
        f32p = ctypes.POINTER(ctypes.c_float)
        written = self._lib.cr_model_run(
            ctypes.byref(self.params),
            ctypes.byref(self.state),
            n,
            a.ctypes.data_as(f32p),
            b.ctypes.data_as(f32p),
            c.ctypes.data_as(f32p),
            dt,
            torque.ctypes.data_as(f32p),
            phase.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
            theta.ctypes.data_as(f32p),
            events,
            events_cap,
            ctypes.byref(total),
        )
        found = [(events[i].step, events[i].offset, events[i].phase) for i in range(written)]
        return ModelRun(torque, phase, theta, found, total.value)

    def step(self, phi: float, phi_dot: float, phi_ddot: float, dt: float) -> float:
        """One step; returns T [N·m]."""
        return float(
            self._lib.cr_model_step_export(
                ctypes.byref(self.params), ctypes.byref(self.state), phi, phi_dot, phi_ddot, dt
            )
        )


def simulate_firmware(
    params: StickSlipParams,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float = 0.001,
) -> Trace:
    """:func:`backend.model.simulation.simulate` with the C core's float32 model as renderer.

    The same trace (columns, events) as the Python renderer: prescribed motion feeds the true
    φ, φ̇, φ̈; the virtual hand runs the simulated knee, the estimator and the actuator chain,
    with the model step done by the firmware core at period ``dt`` [s].
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if dt > duration:
        raise ValueError(f"dt ({dt} s) must not exceed duration ({duration} s)")
    n = round(duration / dt)
    columns = {name: np.zeros(n + 1) for name in TRACE_COLUMNS}
    columns["t"] = np.arange(n + 1, dtype=np.float64) * dt
    if isinstance(drive, VirtualHand):
        events = _run_hand(params, drive, dt, columns)
    else:
        events = _run_prescribed(params, drive, dt, columns)
    return Trace(columns, tuple(events))


#: One closed-loop step of a float32 renderer: (step index, φ [rad], φ̇ [rad/s], φ̈ [rad/s²]) →
#: (T [N·m], θ [rad], phase); it may record more (events, component torques) itself.
Stepped = tuple[float, float, int]
RenderStep = Callable[[int, float, float, float], Stepped]


def closed_loop(
    start: Callable[[float], RenderStep],
    hand: VirtualHand,
    dt: float,
    chain: ActuatorChain,
    columns: dict[str, npt.NDArray[np.float64]],
) -> None:
    """The closed loop, step by step: knee plant and hand → encoder φ → estimator → the
    renderer ``start(φ₀)`` returns → actuator chain → the next step's current. Fills the trace
    ``columns`` (``crepitus simulate --renderer firmware``, with or without components)."""
    plant = KneePlant(None, hand)
    per_rad = plant.config.counts_per_radian
    estimator = MotionEstimator()
    phi = round(plant.link_angle * per_rad) / per_rad
    estimator.reset(phi)
    step = start(phi)
    columns["phi"][0] = phi
    columns["phase"][0] = 1
    command = 0.0
    for i in range(1, len(columns["t"])):
        plant.step(command, dt)
        phi = round(plant.link_angle * per_rad) / per_rad
        velocity, acceleration = estimator.update(phi, dt)
        torque, theta, phase = step(i, phi, velocity, acceleration)
        command = chain.current(torque, velocity)
        columns["phi"][i] = phi
        columns["phi_dot"][i] = velocity
        columns["theta"][i] = theta
        columns["torque"][i] = torque
        columns["phase"][i] = phase
        columns["command"][i] = command
        columns["hand_torque"][i] = plant.hand_torque


def float32_inputs(
    phi: npt.ArrayLike, phi_dot: npt.ArrayLike, phi_ddot: npt.ArrayLike
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """φ, φ̇, φ̈ as contiguous float32 arrays of one length, for the C batch steppers."""
    a = np.ascontiguousarray(phi, dtype=np.float32)
    b = np.ascontiguousarray(phi_dot, dtype=np.float32)
    c = np.ascontiguousarray(phi_ddot, dtype=np.float32)
    if len(b) != len(a) or len(c) != len(a):
        raise ValueError("phi, phi_dot and phi_ddot must have the same length")
    return a, b, c


def _run_hand(
    params: StickSlipParams,
    hand: VirtualHand,
    dt: float,
    columns: dict[str, npt.NDArray[np.float64]],
) -> list[tuple[float, Phase]]:
    """The closed loop with the C stick-slip model; returns the events (exact times)."""
    events: list[tuple[float, Phase]] = []

    def start(phi: float) -> RenderStep:
        model = CModel(params, phi=phi)

        def step(i: int, phi: float, velocity: float, acceleration: float) -> Stepped:
            batch = model.run([phi], [velocity], [acceleration], dt, events_cap=CR_MAX_EVENTS)
            events.extend(((i - 1) * dt + offset, Phase(p)) for _, offset, p in batch.events)
            return float(batch.torque[0]), float(batch.theta[0]), int(batch.phase[0])

        return step

    closed_loop(start, hand, dt, ActuatorChain(), columns)
    return events


def _run_prescribed(
    params: StickSlipParams,
    drive: Trajectory,
    dt: float,
    columns: dict[str, npt.NDArray[np.float64]],
) -> list[tuple[float, Phase]]:
    """Prescribed motion in one batch: the true φ, φ̇, φ̈ into the C model. Fills ``columns``;
    returns the events."""
    chain = ActuatorChain()
    kinematics = np.array([drive.kinematics(float(x)) for x in columns["t"]])
    phi0, v0, _ = kinematics[0]
    model = CModel(params, phi=float(phi0), phi_dot=float(v0))
    run = model.run(kinematics[1:, 0], kinematics[1:, 1], kinematics[1:, 2], dt)
    columns["phi"] = kinematics[:, 0].copy()
    columns["phi_dot"] = kinematics[:, 1].copy()
    columns["theta"][1:] = run.theta
    columns["torque"][1:] = run.torque
    columns["phase"][0] = 1
    columns["phase"][1:] = run.phase
    columns["command"] = np.array(
        [
            chain.current(float(T), float(v))
            for T, v in zip(columns["torque"], columns["phi_dot"], strict=True)
        ]
    )
    return [(step * dt + offset, Phase(p)) for step, offset, p in run.events]
