"""A render model as the firmware holds it: kind codes and float32 value vectors, the
RENDER_MODEL parts that carry them, and the firmware's refusals in words.

For each component a kind code (``CR_KIND_*``) and a flat vector of values (the layouts are
listed at the top of ``firmware/core/components.c`` and named in :data:`FIELDS`). The same
encoding is stepped in-process by :class:`~backend.hardware.firmware_components.CRenderModel`
and sent over the wire by ``SerialDevice.upload_render_model`` (:func:`model_parts`,
docs/protocol.md "Component models"). Pure: no I/O, no clock.

The roughness profile crosses as its coefficients: the twelve frequencies, amplitudes and
phases that ``numpy.random.default_rng(seed)`` draws in
:func:`backend.model.components.roughness.profile`, with the table grid and 1/peak; the firmware
evaluates the sum at the grid angle Python's table holds (docs/firmware.md), and
:func:`roughness_coefficients` checks that they reproduce the table of the parameters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from backend.hardware.protocol_model import MODEL_MAX_VALUES, ModelOp, RenderModelPart
from backend.model.components.base import RE35_LIMITS
from backend.model.components.contracture import ContractureParams
from backend.model.components.crepitus import CrepitusParams
from backend.model.components.rigidity import RigidityParams
from backend.model.components.roughness import RoughnessParams
from backend.model.components.slip_transient import SlipTransientParams
from backend.model.components.spasticity import SpasticityParams
from backend.model.params import PAPER_BEST, StickSlipParams
from backend.model.render import Component, RenderModel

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
class ComponentEncodingError(ValueError):
    """A render model the firmware cannot hold (too many components, an unknown kind)."""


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
