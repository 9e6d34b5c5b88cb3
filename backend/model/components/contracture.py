"""``contracture``: a restricted range of motion with a soft, firm or hard end-feel.

Beyond a limit angle φ_c [rad] the knee meets a nonlinear spring and a damper. With s = +1 for a
limit of flexion (φ > φ_c resisted), −1 for a limit of extension, and Δ = s·(φ − φ_c):

    T = s·K₀·δ·(e^(Δ/δ) − 1) + B·φ̇·S(Δ/δ)   for Δ > 0,   0 otherwise,

clamped to ±T_max [N·m]. K₀ [N·m/rad] is the initial stiffness, δ [rad] the toe length over which
the stiffness grows e-fold (the exponential toe region of soft tissue, Fung 1967), B [N·m·s/rad]
the damping, faded in by the smoothstep S so nothing steps at the limit. The end-feels
(Cyriax's soft, firm, hard; Magee, Orthopedic Physical Assessment) set the defaults:

| end-feel | K₀ [N·m/rad] | δ [rad] | B [N·m·s/rad] | travel to 2.4 N·m |
|---|---|---|---|---|
| soft (tissue approximation) | 2 | 0.25 | 0.1 | ≈ 0.44 rad |
| firm (capsular, ligamentous) | 5 | 0.08 | 0.2 | ≈ 0.16 rad |
| hard (bony block) | 20 | 0.02 | 0.3 | ≈ 0.04 rad |

Passivity: the spring depends on φ alone (a potential) and the damper dissipates; the clamp is
non-decreasing, so ∫T·φ̇ dt ≥ 0 over any cycle. :func:`check_limits` keeps the whole end-feel,
up to the angle where the spring reaches T_max, inside the profile's joint range. Pure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final, NamedTuple

from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    DeviceLimits,
    check_keys,
    choice,
    number,
    smoothstep,
)

KIND = "contracture"
SIDES = ("flexion", "extension")
END_FEELS: Final = {
    "soft": (2.0, 0.25, 0.1),
    "firm": (5.0, 0.08, 0.2),
    "hard": (20.0, 0.02, 0.3),
}


@dataclass(frozen=True, slots=True)
class ContractureParams:
    """Parameters of a contracture (equation in the module docstring).

    Attributes:
        limit_angle: φ_c [rad], inside the profile's joint range.
        side: ``"flexion"`` (limits flexion) or ``"extension"``.
        end_feel: ``"soft"``, ``"firm"`` or ``"hard"``: the defaults of the three below.
        stiffness: K₀ [N·m/rad], > 0; None = the end-feel's.
        toe: δ [rad], > 0; None = the end-feel's.
        damping: B [N·m·s/rad], ≥ 0; None = the end-feel's.
        max_torque: T_max [N·m], > 0.
    """

    limit_angle: float = 1.2
    side: str = "flexion"
    end_feel: str = "firm"
    stiffness: float | None = None
    toe: float | None = None
    damping: float | None = None
    max_torque: float = 2.4
    travel: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        choice(KIND, "side", self.side, SIDES)
        choice(KIND, "end_feel", self.end_feel, tuple(END_FEELS))
        defaults = dict(zip(("stiffness", "toe", "damping"), END_FEELS[self.end_feel],
                            strict=True))
        for name, unit, rule in (
            ("stiffness", "N·m/rad", "> 0"), ("toe", "rad", "> 0"), ("damping", "N·m·s/rad", "≥ 0")
        ):
            value = getattr(self, name)
            value = defaults[name] if value is None else value
            ok = isinstance(value, int | float) and (value >= 0 if name == "damping" else value > 0)
            object.__setattr__(self, name, number(KIND, name, value, unit, rule, bool(ok)))
        number(KIND, "limit_angle", self.limit_angle, "rad", "finite")
        object.__setattr__(self, "limit_angle", float(self.limit_angle))
        number(KIND, "max_torque", self.max_torque, "N·m", "> 0", self.max_torque > 0)
        object.__setattr__(self, "max_torque", float(self.max_torque))
        k0, toe = self.k0, self.delta
        object.__setattr__(self, "travel", toe * math.log1p(self.max_torque / (k0 * toe)))

    @property
    def k0(self) -> float:
        assert self.stiffness is not None
        return self.stiffness

    @property
    def delta(self) -> float:
        assert self.toe is not None
        return self.toe

    @property
    def sign(self) -> int:
        return 1 if self.side == "flexion" else -1


class ContractureState(NamedTuple):
    """φ [rad] at this instant (the torque is a function of φ and φ̇)."""

    phi: float


def torque(params: ContractureParams, phi: float, phi_dot: float) -> float:
    """T [N·m] at φ [rad] and φ̇ [rad/s]."""
    s = params.sign
    depth = s * (phi - params.limit_angle)
    if depth <= 0.0:
        return 0.0
    toe = params.delta
    spring = params.k0 * toe * math.expm1(min(depth, params.travel) / toe)
    assert params.damping is not None
    total = s * spring + params.damping * phi_dot * smoothstep(depth / toe)
    limit = params.max_torque
    return limit if total > limit else -limit if total < -limit else total


def initial_state(params: ContractureParams, phi: float, phi_dot: float) -> ContractureState:
    return ContractureState(phi)


def step(
    params: ContractureParams,
    state: ContractureState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[ContractureState, float]:
    """T at the new φ [rad], φ̇ [rad/s]."""
    return ContractureState(phi), torque(params, phi, phi_dot)


def check_limits(params: ContractureParams, limits: DeviceLimits, dt: float) -> None:
    """The limit and the whole end-feel (to T_max) lie inside the joint range."""
    end = params.limit_angle + params.sign * params.travel
    lo, hi = limits.joint_min, limits.joint_max
    for name, angle in (("limit_angle", params.limit_angle), ("limit_angle + travel", end)):
        if not lo < angle < hi:
            raise ComponentError(
                f"{KIND}: {name} [rad] must lie inside the joint range ({lo:g}, {hi:g}) rad, "
                f"got {angle:.4g} (the end-feel reaches max_torque {params.travel:.3g} rad "
                "beyond the limit)"
            )


_FIELDS = ("limit_angle", "side", "end_feel", "stiffness", "toe", "damping", "max_torque")


def from_table(table: Mapping[str, Any]) -> ContractureParams:
    """From TOML: the field names of :class:`ContractureParams`."""
    check_keys(KIND, table, _FIELDS)
    return ContractureParams(**dict(table))


def as_table(params: ContractureParams) -> dict[str, Any]:
    return {name: getattr(params, name) for name in _FIELDS}


def _stiffness(params: ContractureParams) -> float:
    """Largest spring slope, at T_max: K₀·e^(travel/δ) = K₀ + T_max/δ [N·m/rad]."""
    return params.k0 + params.max_torque / params.delta


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=ContractureParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="toe",
    stiffness=_stiffness,
    peak_torque=lambda p: p.max_torque,
    check_limits=check_limits,
)

