"""The firmware's refusals of a render model in words: the names of each kind's values (the
layouts of ``firmware/core/components.c``), their units, the result codes, and
:func:`describe_refusal`, which names the component and the field the device refused.
"""

from __future__ import annotations

import math
from typing import Final

from backend.hardware.component_encoding import ROUGHNESS_TERMS, encode_model
from backend.model.components.slip_transient import SlipTransientParams
from backend.model.render import Component, RenderModel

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


class FirmwareModelRefused(ValueError):
    """The firmware's checks refused a render model; the message names component and field."""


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
