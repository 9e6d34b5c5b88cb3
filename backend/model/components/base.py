"""The rendering-component contract, the device limits it is checked against, and shared helpers.

A rendering component is pure, as :func:`backend.model.stick_slip.step` is: a frozen, validated
parameter dataclass (units in its docstring), an immutable state, and

    step(params, state, φ, φ̇, φ̈, dt) → (state, T)

with φ [rad], φ̇ [rad/s], φ̈ [rad/s²] the shaft's motion at the end of the period dt [s] and T
[N·m] the torque presented there. Sign convention as in the stick-slip model: + φ̇ is flexion and
a positive T opposes positive (flexion) motion, so the motor applies −T. Power taken from the
wearer is T·φ̇ ≥ 0 for a dissipative element.

A :class:`ComponentKind` bundles one kind's functions for :mod:`backend.model.render`:
``initial_state``, ``step``, the TOML constructor, the stiffness and damping bounds used by the
sampled-spring passivity check, and the torque bound. Nothing here reads a clock or does I/O;
everything is immutable and may be shared between threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, Final


class ComponentError(ValueError):
    """A component's parameters are invalid; the message names the component, field and unit."""


@dataclass(frozen=True, slots=True)
class DeviceLimits:
    """What the dummy can deliver, against which render models are validated.

    The defaults are ``profiles/re35_dummy.toml`` and the simulated knee's current loop: torque
    limit = current_limit · k_t · N · η = 1.5 A × 0.0302 N·m/A × 86 × 0.72 = 2.80 N·m at the
    joint, of which the gear-friction compensation (0.8 × 0.2 N·m) may use 0.16 N·m.

    Attributes:
        torque_limit: joint torque at the current limit [N·m], > 0.
        compensation_headroom: torque reserved for gear-friction compensation [N·m], ≥ 0.
        joint_min: the profile's safe joint range, lower end [rad].
        joint_max: upper end [rad], > joint_min.
        current_bandwidth_hz: the current loop's bandwidth [Hz], > 0.
        physical_damping: damping physically present at the joint that a sampled virtual
            spring may rely on (Colgate and Schenkel: b > K·T/2) [N·m·s/rad], > 0. The default,
            0.3 N·m·s/rad, is the relaxed wearer's passive knee damping of the simulated knee
            (``KneeConfig.leg_damping``); see docs/model.md.
    """

    torque_limit: float = 1.5 * 0.0302 * 86.0 * 0.72
    compensation_headroom: float = 0.8 * 0.2
    joint_min: float = -0.35
    joint_max: float = 2.4
    current_bandwidth_hz: float = 1000.0
    physical_damping: float = 0.3

    def __post_init__(self) -> None:
        for name, unit, ok in (
            ("torque_limit", "N·m", self.torque_limit > 0),
            ("compensation_headroom", "N·m", 0 <= self.compensation_headroom < self.torque_limit),
            ("joint_min", "rad", True),
            ("joint_max", "rad", self.joint_max > self.joint_min),
            ("current_bandwidth_hz", "Hz", self.current_bandwidth_hz > 0),
            ("physical_damping", "N·m·s/rad", self.physical_damping > 0),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ValueError(f"device limits: {name} [{unit}] is out of range, got {value!r}")

    @property
    def presentable_torque(self) -> float:
        """The largest torque a render model may present [N·m]: limit minus compensation."""
        return self.torque_limit - self.compensation_headroom


#: The RE35 dummy of ``profiles/re35_dummy.toml``.
RE35_LIMITS: Final = DeviceLimits()


@dataclass(frozen=True, slots=True)
class ComponentKind:
    """One kind of rendering component: its parameter type and its pure functions.

    Attributes:
        kind: the name used in TOML (``kind = "crepitus"``) and in trace columns.
        params_type: the frozen parameter dataclass.
        from_table: builds parameters from a TOML table (without ``kind``/``name``).
        as_table: the parameters as a TOML-able dict (inverse of ``from_table``).
        initial_state: (params, φ [rad], φ̇ [rad/s]) → the state at rest (T = 0).
        step: (params, state, φ, φ̇, φ̈, dt) → (state, T [N·m]).
        stiffness_parameter: the parameter that sets the stiffness, for error messages.
        stiffness: params → the largest dT/dφ the component renders [N·m/rad].
        peak_torque: params → a bound on |T| [N·m].
        theta_phase: state → (θ [rad], phase 1 stick / 0 slip) for the trace, or None for a
            component without a stick-slip object.
        check_limits: (params, limits, dt) → None, raising :class:`ComponentError` for a
            parameter the device or the period cannot render (besides the passivity bound).
        follows: params → (kind, params) of a model this component steps inside itself (the
            slip transient's trigger), so that a render model holding an equal component can
            share that component's new state instead of stepping it twice.
        step_following: as ``step``, given that followed model's new state as the third
            argument; it returns exactly what ``step`` returns.
    """

    kind: str
    params_type: type
    from_table: Callable[[Mapping[str, Any]], Any]
    as_table: Callable[[Any], dict[str, Any]]
    initial_state: Callable[[Any, float, float], Any]
    step: Callable[[Any, Any, float, float, float, float], tuple[Any, float]]
    stiffness_parameter: str
    stiffness: Callable[[Any], float]
    peak_torque: Callable[[Any], float]
    theta_phase: Callable[[Any], tuple[float, int]] | None = None
    check_limits: Callable[[Any, DeviceLimits, float], None] | None = None
    follows: Callable[[Any], tuple[str, Any]] | None = None
    step_following: Callable[[Any, Any, Any, float, float, float, float], tuple[Any, float]] | (
        None
    ) = None


def number(kind: str, name: str, value: object, unit: str, rule: str, ok: bool = True) -> float:
    """``value`` as a float, or :class:`ComponentError` naming kind, field, unit and rule."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ComponentError(f"{kind}: {name} must be a number in {unit}, got {value!r}")
    if not math.isfinite(value):
        raise ComponentError(f"{kind}: {name} [{unit}] must be finite, got {value!r}")
    if not ok:
        raise ComponentError(f"{kind}: {name} [{unit}] must be {rule}, got {value!r}")
    return float(value)


def choice(kind: str, name: str, value: object, accepted: tuple[str, ...]) -> str:
    """``value`` if it is one of ``accepted``, else :class:`ComponentError` listing them."""
    if not isinstance(value, str) or value not in accepted:
        raise ComponentError(
            f"{kind}: {name} must be one of {', '.join(repr(a) for a in accepted)}, got {value!r}"
        )
    return value


def check_keys(kind: str, table: Mapping[str, Any], accepted: tuple[str, ...]) -> None:
    """Refuse unknown keys, listing the accepted ones."""
    unknown = sorted(set(table) - set(accepted))
    if unknown:
        raise ComponentError(
            f"{kind}: unknown parameter {', '.join(unknown)} (accepted: {', '.join(accepted)})"
        )


def dataclass_table(params: Any) -> dict[str, Any]:
    """A flat parameter dataclass as a dict of its init fields (None values left out)."""
    out: dict[str, Any] = {}
    for f in fields(params):
        if not f.init:
            continue
        value = getattr(params, f.name)
        if value is None:
            continue
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def smoothstep(x: float) -> float:
    """C¹ ramp: 0 for x ≤ 0, 3x² − 2x³ on (0, 1), 1 for x ≥ 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


def clamp(value: float, limit: float) -> float:
    """``value`` within ±limit (limit ≥ 0)."""
    return limit if value > limit else -limit if value < -limit else value
