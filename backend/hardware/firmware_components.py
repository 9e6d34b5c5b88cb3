"""The firmware's symptom library (``firmware/core/components.c``) stepped from Python through
ctypes: :class:`CRenderModel` (parity tests, benchmarks) and :func:`simulate_firmware_model`.

The encoding of a model into kind codes and float32 value vectors, and its upload messages, are
:mod:`backend.hardware.component_encoding`; a refusal in words is
:mod:`backend.hardware.component_refusals`.

Not thread-safe: one owner steps a :class:`CRenderModel`.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from backend.hardware.component_encoding import (
    COMPONENT_VALUES,
    MAX_COMPONENTS,
    FirmwareModelRefused,
    encode_model,
)
from backend.hardware.component_refusals import describe_refusal
from backend.hardware.firmware_lib import library
from backend.hardware.firmware_model import (
    RenderStep,
    Stepped,
    closed_loop,
    float32_inputs,
)
from backend.model.actuator import ActuatorChain
from backend.model.components import DeviceLimits
from backend.model.components.base import RE35_LIMITS
from backend.model.drive import Trajectory, VirtualHand
from backend.model.render import RenderModel
from backend.model.simulation import TRACE_COLUMNS, Trace
from backend.model.stick_slip import Phase

# -- the C structs --------------------------------------------------------------------------


class RenderLimits(ctypes.Structure):
    """``cr_render_limits``: period [s], damping b [N·m·s/rad], presentable torque [N·m],
    joint range [rad], current bandwidth [Hz]."""

    _fields_ = [
        ("period", ctypes.c_float),
        ("damping", ctypes.c_float),
        ("presentable", ctypes.c_float),
        ("joint_min", ctypes.c_float),
        ("joint_max", ctypes.c_float),
        ("bandwidth_hz", ctypes.c_float),
    ]


class Refusal(ctypes.Structure):
    """``cr_refusal``."""

    _fields_ = [
        ("result", ctypes.c_uint8),
        ("component", ctypes.c_uint8),
        ("field", ctypes.c_uint8),
        ("bound", ctypes.c_float),
    ]


def render_limits(limits: DeviceLimits, dt: float) -> RenderLimits:
    """The firmware's limits for :class:`DeviceLimits` at render period dt [s]."""
    return RenderLimits(
        dt,
        limits.physical_damping,
        limits.presentable_torque,
        limits.joint_min,
        limits.joint_max,
        limits.current_bandwidth_hz,
    )


_bound: ctypes.CDLL | None = None


def _library() -> ctypes.CDLL:
    global _bound
    if _bound is not None:
        return _bound
    lib = library()
    p, size_t, f32 = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_float
    f32p = ctypes.POINTER(ctypes.c_float)
    u8p = ctypes.POINTER(ctypes.c_uint8)
    lib.cr_components_model_size.restype = size_t
    lib.cr_components_state_size.restype = size_t
    lib.cr_components_load.argtypes = [
        p,
        ctypes.c_uint8,
        u8p,
        f32p,
        u8p,
        ctypes.POINTER(RenderLimits),
        ctypes.POINTER(Refusal),
    ]
    lib.cr_components_load.restype = ctypes.c_uint8
    lib.cr_components_init.argtypes = [p, p, f32, f32]
    lib.cr_components_run.argtypes = [p, p, size_t, f32p, f32p, f32p, f32, f32p, f32p, u8p, f32p]
    lib.cr_components_run.restype = ctypes.c_uint32
    lib.cr_components_roughness_factor.argtypes = [p, ctypes.c_uint8, f32]
    lib.cr_components_roughness_factor.restype = f32
    _bound = lib
    return lib


@dataclass(frozen=True)
class ComponentsRun:
    """The float32 render model's outputs over a batch: T [N·m], each component's T_i [N·m]
    (shape n × components), phase and θ [rad] of the first stick-slip object, slips counted."""

    torque: npt.NDArray[np.float32]
    parts: npt.NDArray[np.float32]
    phase: npt.NDArray[np.uint8]
    theta: npt.NDArray[np.float32]
    slips: int


class CRenderModel:
    """A :class:`RenderModel` loaded into the firmware's C render model and stepped from Python.

    Args:
        model: the render model.
        dt: the render period the firmware checks it at [s].
        limits: what the device can deliver (:data:`RE35_LIMITS` by default).
        phi: φ at rest [rad]; phi_dot: φ̇ [rad/s].

    Raises:
        FirmwareModelRefused: the firmware's own checks refused it (in words).
        ComponentEncodingError: the firmware cannot hold it.
    """

    def __init__(
        self,
        model: RenderModel,
        dt: float,
        limits: DeviceLimits = RE35_LIMITS,
        phi: float = 0.0,
        phi_dot: float = 0.0,
    ) -> None:
        self._lib = _library()
        self.model = model
        encoded = encode_model(model)
        count = len(encoded)
        kinds = (ctypes.c_uint8 * MAX_COMPONENTS)(*(k for k, _ in encoded))
        lengths = (ctypes.c_uint8 * MAX_COMPONENTS)(*(len(v) for _, v in encoded))
        values = np.zeros((MAX_COMPONENTS, COMPONENT_VALUES), dtype=np.float32)
        for i, (_, vector) in enumerate(encoded):
            values[i, : len(vector)] = vector
        self._model = ctypes.create_string_buffer(int(self._lib.cr_components_model_size()) + 16)
        self._state = ctypes.create_string_buffer(int(self._lib.cr_components_state_size()) + 16)
        refusal = Refusal()
        result = self._lib.cr_components_load(
            self._model,
            count,
            kinds,
            values.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
            lengths,
            ctypes.byref(render_limits(limits, dt)),
            ctypes.byref(refusal),
        )
        if result != 0:
            raise FirmwareModelRefused(
                describe_refusal(
                    model,
                    result,
                    refusal.component,
                    refusal.field,
                    refusal.bound,
                    rate_hz=1.0 / dt,
                    damping=limits.physical_damping,
                )
            )
        self.count = count
        self.reset(phi, phi_dot)

    def roughness_factor(self, component: int, phi: float) -> float:
        """1 + depth·p(φ) of roughness component ``component`` at φ [rad], as the firmware
        evaluates it (0 for a component of another kind)."""
        return float(self._lib.cr_components_roughness_factor(self._model, component, phi))

    def reset(self, phi: float = 0.0, phi_dot: float = 0.0) -> None:
        """Every component at rest at φ [rad], φ̇ [rad/s] (as ``render.initial_state``)."""
        self._lib.cr_components_init(self._model, self._state, phi, phi_dot)

    def run(
        self,
        phi: npt.ArrayLike,
        phi_dot: npt.ArrayLike,
        phi_ddot: npt.ArrayLike,
        dt: float,
    ) -> ComponentsRun:
        """Step once per sample of φ [rad], φ̇ [rad/s], φ̈ [rad/s²] at period dt [s]."""
        a, b, c = float32_inputs(phi, phi_dot, phi_ddot)
        n = len(a)
        torque = np.zeros(n, dtype=np.float32)
        parts = np.zeros((n, self.count), dtype=np.float32)
        phase = np.zeros(n, dtype=np.uint8)
        theta = np.zeros(n, dtype=np.float32)
        f32p = ctypes.POINTER(ctypes.c_float)
        slips = self._lib.cr_components_run(
            self._model,
            self._state,
            n,
            a.ctypes.data_as(f32p),
            b.ctypes.data_as(f32p),
            c.ctypes.data_as(f32p),
            dt,
            torque.ctypes.data_as(f32p),
            parts.ctypes.data_as(f32p),
            phase.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
            theta.ctypes.data_as(f32p),
        )
        return ComponentsRun(torque, parts, phase, theta, int(slips))


def simulate_firmware_model(
    model: RenderModel,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float = 0.001,
    actuator: ActuatorChain | None = None,
    limits: DeviceLimits = RE35_LIMITS,
) -> Trace:
    """:func:`backend.model.simulation.simulate` of a render model with the firmware's float32
    render model as renderer (``crepitus simulate --renderer firmware --model/--preset``).

    The same trace as the Python renderer: the trace columns and one ``torque_<name>`` column
    per component, phase changes at the control sample where they are seen. Prescribed motion
    feeds the true φ, φ̇, φ̈; the virtual hand runs the simulated knee, the estimator and the
    actuator chain. The model is checked by the firmware at period ``dt`` [s] against
    ``limits`` (:class:`FirmwareModelRefused` in words).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if dt > duration:
        raise ValueError(f"dt ({dt} s) must not exceed duration ({duration} s)")
    chain = actuator if actuator is not None else ActuatorChain()
    n = round(duration / dt)
    names = TRACE_COLUMNS + model.columns
    columns = {name: np.zeros(n + 1) for name in names}
    columns["t"] = np.arange(n + 1, dtype=np.float64) * dt
    if isinstance(drive, VirtualHand):
        _run_hand(model, drive, dt, limits, chain, columns)
    else:
        _run_prescribed(model, drive, dt, limits, chain, columns)
    phase = columns["phase"]
    changes = np.flatnonzero(np.diff(phase) != 0) + 1
    events = tuple((float(columns["t"][i]), Phase(int(phase[i]))) for i in changes)
    return Trace(columns, events, model.columns)


def _run_hand(
    model: RenderModel,
    hand: VirtualHand,
    dt: float,
    limits: DeviceLimits,
    chain: ActuatorChain,
    columns: dict[str, npt.NDArray[np.float64]],
) -> None:
    """The closed loop with the float32 render model; also fills the component columns."""

    def start(phi: float) -> RenderStep:
        c_model = CRenderModel(model, dt, limits, phi=phi)

        def step(i: int, phi: float, velocity: float, acceleration: float) -> Stepped:
            run = c_model.run([phi], [velocity], [acceleration], dt)
            for k, column in enumerate(model.columns):
                columns[column][i] = float(run.parts[0, k])
            return float(run.torque[0]), float(run.theta[0]), int(run.phase[0])

        return step

    closed_loop(start, hand, dt, chain, columns)


def _run_prescribed(
    model: RenderModel,
    drive: Trajectory,
    dt: float,
    limits: DeviceLimits,
    chain: ActuatorChain,
    columns: dict[str, npt.NDArray[np.float64]],
) -> None:
    """Fill ``columns`` for a prescribed motion: the true φ, φ̇, φ̈ feed the float32 model."""
    kinematics = np.array([drive.kinematics(float(x)) for x in columns["t"]])
    phi0, v0, _ = kinematics[0]
    c_model = CRenderModel(model, dt, limits, phi=float(phi0), phi_dot=float(v0))
    run = c_model.run(kinematics[1:, 0], kinematics[1:, 1], kinematics[1:, 2], dt)
    columns["phi"] = kinematics[:, 0].copy()
    columns["phi_dot"] = kinematics[:, 1].copy()
    columns["theta"][1:] = run.theta
    columns["torque"][1:] = run.torque
    columns["phase"][0] = 1
    columns["phase"][1:] = run.phase
    for k, column in enumerate(model.columns):
        columns[column][1:] = run.parts[:, k]
    columns["command"] = np.array(
        [
            chain.current(float(T), float(v))
            for T, v in zip(columns["torque"], columns["phi_dot"], strict=True)
        ]
    )
