"""The firmware's symptom library (``firmware/core/components.c``) from Python, through ctypes.

A :class:`~backend.model.render.RenderModel` is encoded here into what the firmware renders:
for each component a kind code and a flat vector of float32 values (the layouts are listed at
the top of ``components.c`` and in :data:`FIELDS`). The same encoding is stepped in-process by
:class:`CRenderModel` (parity tests, benchmarks) and sent over the wire by
:meth:`SerialDevice.upload_render_model <backend.hardware.serial_device.SerialDevice>` in
RENDER_MODEL messages (docs/protocol.md). The firmware checks the values itself (ranges, what
the device can present, the passivity bound at its own period); :func:`describe_refusal` puts a
refusal in words, naming the component and the field.

The roughness profile crosses as its coefficients: the twelve frequencies, amplitudes and
phases that ``numpy.random.default_rng(seed)`` draws in
:func:`backend.model.components.roughness.profile`, with the table grid and 1/peak. The
firmware evaluates the sum at the grid angle Python's table holds, so the profile is the same
function of angle; :func:`encode_component` checks that against the table of the parameters.

Not thread-safe: one owner steps a :class:`CRenderModel`.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from backend.hardware.firmware_lib import library
from backend.hardware.protocol_messages import MODEL_MAX_VALUES, ModelOp, RenderModelPart
from backend.model.actuator import ActuatorChain
from backend.model.components import DeviceLimits
from backend.model.components.base import RE35_LIMITS
from backend.model.components.contracture import ContractureParams
from backend.model.components.crepitus import CrepitusParams
from backend.model.components.rigidity import RigidityParams
from backend.model.components.roughness import RoughnessParams
from backend.model.components.slip_transient import SlipTransientParams
from backend.model.components.spasticity import SpasticityParams
from backend.model.drive import Trajectory, VirtualHand
from backend.model.estimator import MotionEstimator
from backend.model.knee import KneePlant
from backend.model.params import PAPER_BEST, StickSlipParams
from backend.model.render import Component, RenderModel
from backend.model.simulation import TRACE_COLUMNS, Trace
from backend.model.stick_slip import Phase

#: Most components in a firmware render model (``CR_MAX_COMPONENTS``).
MAX_COMPONENTS: Final = 8
#: Values per component slot (``CR_COMPONENT_VALUES``).
COMPONENT_VALUES: Final = 64
#: Terms of the roughness profile (``CR_ROUGHNESS_TERMS``; Python's ``roughness._TERMS``).
ROUGHNESS_TERMS: Final = 12
#: The current loop's bandwidth the device is told by default [Hz] (``DeviceLimits``' default).
DEFAULT_BANDWIDTH_HZ: Final = RE35_LIMITS.current_bandwidth_hz
#: ``CR_KIND_*`` codes.
KIND_CODES: Final = {
    "crepitus": 1,
    "roughness": 2,
    "slip_transient": 3,
    "spasticity": 4,
    "rigidity": 5,
    "contracture": 6,
}
_SYMBOLS: Final = ("J", "k_r", "T_k", "T_smax")
_CREPITUS: Final = (
    *_SYMBOLS,
    "window (set)",
    "window[0] (φ_lo)",
    "window[1] (φ_hi)",
    "taper",
    "direction",
    "direction_velocity",
    "extension (set)",
    *(f"extension.{s}" for s in _SYMBOLS),
)
_ROUGHNESS: Final = (
    *_SYMBOLS,
    "grains_per_radian",
    "depth",
    "modulate_kinetic",
    "profile_range[0] (table origin)",
    "table spacing",
    "table length",
    "profile 1/peak",
    *(f"profile frequency {i}" for i in range(ROUGHNESS_TERMS)),
    *(f"profile amplitude {i}" for i in range(ROUGHNESS_TERMS)),
    *(f"profile phase {i}" for i in range(ROUGHNESS_TERMS)),
)
_SLIP_HEAD: Final = (
    "trigger (kind)",
    "trigger (followed component)",
    "amplitude",
    "decay",
    "frequency",
    "max_torque",
)
#: Field names of each kind's value vector, for refusals in words (a slip transient's trigger
#: values follow its head, named ``trigger.<field>``).
FIELDS: Final[dict[str, tuple[str, ...]]] = {
    "crepitus": _CREPITUS,
    "roughness": _ROUGHNESS,
    "slip_transient": _SLIP_HEAD,
    "spasticity": (
        "stretch_direction",
        "rest_angle",
        "passive_stiffness",
        "passive_damping",
        "threshold",
        "velocity_sensitivity",
        "reflex_stiffness",
        "reflex_saturation",
        "clasp_knife",
        "release_angle",
        "release_width",
        "release_fraction",
        "max_torque",
    ),
    "rigidity": (
        "torque",
        "presliding_stiffness",
        "cogwheel",
        "modulation",
        "tremor_frequency",
        "detent_pitch",
    ),
    "contracture": ("limit_angle", "side", "stiffness", "toe", "damping", "max_torque"),
}
_UNITS: Final = {
    "J": "kg·m²",
    "k_r": "N·m/rad",
    "T_k": "N·m",
    "T_smax": "N·m",
    "taper": "rad",
    "direction_velocity": "rad/s",
    "window[0] (φ_lo)": "rad",
    "window[1] (φ_hi)": "rad",
    "grains_per_radian": "cycles/rad",
    "amplitude": "N·m·s/rad",
    "decay": "s",
    "frequency": "Hz",
    "max_torque": "N·m",
    "rest_angle": "rad",
    "passive_stiffness": "N·m/rad",
    "passive_damping": "N·m·s/rad",
    "threshold": "rad",
    "velocity_sensitivity": "s",
    "reflex_stiffness": "N·m/rad",
    "reflex_saturation": "rad",
    "release_angle": "rad",
    "release_width": "rad",
    "torque": "N·m",
    "presliding_stiffness": "N·m/rad",
    "tremor_frequency": "Hz",
    "detent_pitch": "rad",
    "limit_angle": "rad",
    "stiffness": "N·m/rad",
    "toe": "rad",
    "damping": "N·m·s/rad",
}
#: REPLY / MODEL_REPLY result codes in words (``CR_ERR_*``).
RESULT_WORDS: Final = {
    1: "out of the accepted range",
    2: "above the passivity bound",
    3: "more torque than the device can present",
    4: "the device is rendering; stop it first",
    5: "no render parameters accepted (upload RENDER_PARAMS first)",
    6: "a fault or e-stop is latched; clear it first",
    7: "malformed request",
}


class ComponentEncodingError(ValueError):
    """A render model the firmware cannot hold (too many components, an unknown kind)."""


class FirmwareModelRefused(ValueError):
    """The firmware's checks refused a render model; the message names component and field."""


def _stick_slip(params: StickSlipParams) -> list[float]:
    return [
        params.inertia,
        params.rotary_stiffness,
        params.kinetic_torque,
        params.max_static_torque,
    ]


def _crepitus(p: CrepitusParams) -> list[float]:
    window = p.window
    ext = p.extension
    return [
        *_stick_slip(p.model),
        0.0 if window is None else 1.0,
        0.0 if window is None else window[0],
        0.0 if window is None else window[1],
        p.taper,
        {"both": 0.0, "flexion": 1.0, "extension": -1.0}[p.direction],
        p.direction_velocity,
        0.0 if ext is None else 1.0,
        *(_stick_slip(ext) if ext is not None else [0.0, 0.0, 0.0, 0.0]),
    ]


def roughness_coefficients(
    p: RoughnessParams,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], float]:
    """The profile's frequencies [cycles/rad], amplitudes, phases [rad] and its 1/peak, drawn
    as :func:`backend.model.components.roughness.profile` draws them from the seed."""
    rng = np.random.default_rng(p.seed)
    grains = p.grains_per_radian
    frequencies = rng.uniform(grains / 4.0, grains, ROUGHNESS_TERMS)
    amplitudes = rng.uniform(0.5, 1.0, ROUGHNESS_TERMS)
    phases = rng.uniform(0.0, 2.0 * math.pi, ROUGHNESS_TERMS)
    angles = p.origin + np.arange(len(p.table)) / p.inverse_spacing
    values = np.sin(2.0 * math.pi * np.outer(angles, frequencies) + phases) @ amplitudes
    peak = float(np.max(np.abs(values)))
    factors = 1.0 + p.depth * (values / peak)
    table = np.array([t.max_static_torque for t in p.table]) / p.model.max_static_torque
    if not np.allclose(factors, table, rtol=0.0, atol=1e-9):
        raise ComponentEncodingError(
            "roughness: the profile's coefficients no longer reproduce its table "
            "(backend/model/components/roughness.py changed its generator); update "
            "firmware_components.roughness_coefficients"
        )
    return frequencies, amplitudes, phases, 1.0 / peak


def _roughness(p: RoughnessParams) -> list[float]:
    frequencies, amplitudes, phases, inverse_peak = roughness_coefficients(p)
    return [
        *_stick_slip(p.model),
        p.grains_per_radian,
        p.depth,
        1.0 if p.modulate_kinetic else 0.0,
        p.origin,
        1.0 / p.inverse_spacing,
        float(len(p.table)),
        inverse_peak,
        *frequencies.tolist(),
        *amplitudes.tolist(),
        *phases.tolist(),
    ]


def encode_component(component: Component, follows: int = -1) -> tuple[int, list[float]]:
    """(kind code, values) of one component; ``follows`` is the index of an earlier component
    equal to a slip transient's trigger (``RenderModel.steps``), or −1."""
    p: Any = component.params
    if isinstance(p, CrepitusParams):
        return KIND_CODES["crepitus"], _crepitus(p)
    if isinstance(p, RoughnessParams):
        return KIND_CODES["roughness"], _roughness(p)
    if isinstance(p, SlipTransientParams):
        trigger = p.trigger
        is_crepitus = isinstance(trigger, CrepitusParams)
        body = _crepitus(trigger) if is_crepitus else _roughness(trigger)  # type: ignore[arg-type]
        head = [
            float(KIND_CODES["crepitus" if is_crepitus else "roughness"]),
            float(follows),
            p.amplitude,
            p.decay,
            p.frequency,
            p.max_torque,
        ]
        return KIND_CODES["slip_transient"], head + body
    if isinstance(p, SpasticityParams):
        return KIND_CODES["spasticity"], [
            float(p.sign),
            p.rest_angle,
            p.passive_stiffness,
            p.passive_damping,
            p.threshold,
            p.velocity_sensitivity,
            p.reflex_stiffness,
            p.reflex_saturation,
            1.0 if p.clasp_knife else 0.0,
            p.release_angle,
            p.release_width,
            p.release_fraction,
            p.max_torque,
        ]
    if isinstance(p, RigidityParams):
        return KIND_CODES["rigidity"], [
            p.torque,
            p.presliding_stiffness,
            float(("none", "tremor", "detents").index(p.cogwheel)),
            p.modulation,
            p.tremor_frequency,
            p.detent_pitch,
        ]
    if isinstance(p, ContractureParams):
        return KIND_CODES["contracture"], [
            p.limit_angle,
            float(p.sign),
            p.k0,
            p.delta,
            float(p.damping if p.damping is not None else 0.0),
            p.max_torque,
        ]
    raise ComponentEncodingError(
        f"component {component.name!r}: the firmware has no kind {component.kind!r}"
    )


def encode_model(model: RenderModel) -> list[tuple[int, list[float]]]:
    """Every component's (kind code, values), in model order."""
    if len(model.components) > MAX_COMPONENTS:
        raise ComponentEncodingError(
            f"render model: the firmware holds at most {MAX_COMPONENTS} components, "
            f"got {len(model.components)}"
        )
    encoded = []
    for component, (_, _, shared) in zip(model.components, model.steps, strict=True):
        kind, values = encode_component(component, shared)
        if len(values) > COMPONENT_VALUES:
            raise ComponentEncodingError(
                f"component {component.name!r}: {len(values)} values, at most {COMPONENT_VALUES}"
            )
        encoded.append((kind, values))
    return encoded


def fits(model: RenderModel) -> bool:
    """The firmware can hold ``model`` (count, kinds, value vectors); not its checks."""
    try:
        encode_model(model)
    except ComponentEncodingError:
        return False
    return True


def field_name(component: Component, field: int) -> str:
    """The name of value ``field`` of ``component`` (``trigger.<name>`` inside a slip
    transient's trigger), or ``""`` for none (255)."""
    if field == 255:
        return ""
    names = FIELDS[component.kind]
    if field < len(names):
        return names[field]
    if isinstance(component.params, SlipTransientParams):
        inner = FIELDS[component.params.trigger_kind]
        index = field - len(_SLIP_HEAD)
        if 0 <= index < len(inner):
            return f"trigger.{inner[index]}"
    return f"value {field}"


def describe_refusal(
    model: RenderModel,
    result: int,
    component: int,
    field: int,
    bound: float,
    *,
    rate_hz: float,
    damping: float,
) -> str:
    """A firmware refusal in words, naming the component, the field, the value sent and the
    bound, e.g. ``component 'rigidity' (rigidity): presliding_stiffness = 5000 N·m/rad is
    above the passivity bound 2·b/T = 2000 N·m/rad in total at the device's 10000 Hz (b = 0.1
    N·m·s/rad)``."""
    words = RESULT_WORDS.get(result, f"refused (code {result})")
    if component >= len(model.components):
        return f"render model refused: {words} (bound {bound:g})"
    c = model.components[component]
    name = field_name(c, field)
    where = f"component {c.name!r} ({c.kind})"
    if not name:
        return f"{where} refused: {words} (bound {bound:g})"
    unit = _UNITS.get(name.removeprefix("trigger.").removeprefix("extension."), "")
    values = encode_model(model)[component][1]
    sent = values[field] if field < len(values) else math.nan
    shown = f"{name} = {sent:g} {unit}".rstrip()
    if result == 2:
        return (
            f"{where}: {shown} is above the passivity bound 2·b/T = {bound:g} N·m/rad in total "
            f"(all components' stiffness summed) at the device's {rate_hz:g} Hz "
            f"(b = {damping:g} N·m·s/rad)"
        )
    if result == 3:
        peak = c.spec.peak_torque(c.params)
        return (
            f"{where}: its peak torque {peak:.3g} N·m ({shown}) is more than the device can "
            f"present: at most {bound:.3g} N·m for it (the torque limit less friction "
            "compensation and the other components' peaks)"
        )
    return f"{where}: {shown}: {words} (bound {bound:g} {unit})".rstrip()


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
        p, ctypes.c_uint8, u8p, f32p, u8p, ctypes.POINTER(RenderLimits), ctypes.POINTER(Refusal)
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
        a = np.ascontiguousarray(phi, dtype=np.float32)
        b = np.ascontiguousarray(phi_dot, dtype=np.float32)
        c = np.ascontiguousarray(phi_ddot, dtype=np.float32)
        n = len(a)
        if len(b) != n or len(c) != n:
            raise ValueError("phi, phi_dot and phi_ddot must have the same length")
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


def value_chunks(
    values: Sequence[float], size: int = MODEL_MAX_VALUES
) -> list[tuple[int, list[float]]]:
    """(offset, values) pieces of at most ``size`` values (``CR_MODEL_MAX_VALUES``)."""
    return [(at, list(values[at : at + size])) for at in range(0, len(values), size)]


def model_parts(model: RenderModel, bandwidth_hz: float) -> list[RenderModelPart]:
    """The RENDER_MODEL messages that upload ``model`` (sequence numbers 0): BEGIN with the
    component count and the current-loop bandwidth [Hz], each component's values in pieces,
    COMMIT."""
    encoded = encode_model(model)
    parts = [RenderModelPart(0, ModelOp.BEGIN, len(encoded), 0, 0, (bandwidth_hz,))]
    for index, (kind, values) in enumerate(encoded):
        for offset, chunk in value_chunks(values):
            parts.append(RenderModelPart(0, ModelOp.VALUES, index, kind, offset, tuple(chunk)))
    parts.append(RenderModelPart(0, ModelOp.COMMIT, 0, 0, 0, ()))
    return parts


def carrier_params(model: RenderModel) -> StickSlipParams:
    """The stick-slip parameters RENDER_PARAMS carries before a component model: the model's
    first crepitus, roughness or slip-transient trigger, else the paper's best (RENDER_PARAMS
    needs a valid stick-slip; the committed model replaces it)."""
    for component in model.components:
        p: Any = component.params
        if isinstance(p, SlipTransientParams):
            p = p.trigger
        if isinstance(p, CrepitusParams | RoughnessParams):
            return p.model
    return PAPER_BEST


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
        plant = KneePlant(None, drive)
        per_rad = plant.config.counts_per_radian
        estimator = MotionEstimator()
        phi = round(plant.link_angle * per_rad) / per_rad
        estimator.reset(phi)
        c_model = CRenderModel(model, dt, limits, phi=phi)
        columns["phi"][0] = phi
        columns["phase"][0] = 1
        command = 0.0
        for i in range(1, n + 1):
            plant.step(command, dt)
            phi = round(plant.link_angle * per_rad) / per_rad
            velocity, acceleration = estimator.update(phi, dt)
            run = c_model.run([phi], [velocity], [acceleration], dt)
            torque = float(run.torque[0])
            command = chain.current(torque, velocity)
            columns["phi"][i] = phi
            columns["phi_dot"][i] = velocity
            columns["theta"][i] = float(run.theta[0])
            columns["torque"][i] = torque
            columns["phase"][i] = int(run.phase[0])
            columns["command"][i] = command
            columns["hand_torque"][i] = plant.hand_torque
            for k, column in enumerate(model.columns):
                columns[column][i] = float(run.parts[0, k])
    else:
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
    phase = columns["phase"]
    changes = np.flatnonzero(np.diff(phase) != 0) + 1
    events = tuple((float(columns["t"][i]), Phase(int(phase[i]))) for i in changes)
    return Trace(columns, events, model.columns)
