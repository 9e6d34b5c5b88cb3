"""``spasticity``: velocity-dependent resistance to stretch, following the λ-model.

In Feldman's λ-model the stretch reflex of a muscle switches on when its length exceeds the
threshold λ* = λ − μ·ω, ω being the stretch velocity: the faster the stretch, the earlier the
catch (Levin and Feldman 1994; Calota and Levin 2009 use it to quantify spasticity). With
s = +1 for a muscle stretched by flexion (the quadriceps), −1 for one stretched by extension
(the hamstrings), the stretch is x = s·φ and ω = s·φ̇, and the presented torque is

    T = K_p·(φ − φ_r) + B_p·φ̇ + s·k·r(φ)·min([s·(φ − λ) + μ·ω]⁺, a_sat),

clamped to ±T_max [N·m]:

* passive stiffness K_p [N·m/rad] about the rest angle φ_r [rad] and damping B_p [N·m·s/rad];
* the reflex: gain k [N·m/rad] on the activation [s·(φ − λ) + μ·ω]⁺ [rad], saturating at
  a_sat [rad]; λ [rad] is the catch angle at zero velocity, μ [s] moves it earlier by μ·ω;
* r(φ), the optional **clasp-knife** release: 1 before ``release_angle``, falling smoothly over
  ``release_width`` [rad] to ``release_fraction`` beyond it (the sudden give of a spastic
  muscle, Burke et al. 1970).

Passivity: the activation is non-decreasing in ω, so for stretching (ω > 0) it is at least
its zero-velocity value and for shortening at most, and T·φ̇ ≥ T₀(φ)·φ̇ with T₀ the torque at
zero velocity, which depends on φ alone and is the gradient of a potential. Over any closed
cycle ∫T·φ̇ dt ≥ 0; the clamp is non-decreasing too and keeps this (docs/model.md).
Reflex delay is not modelled. Pure; the state is only the last φ.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    check_keys,
    choice,
    number,
    smoothstep,
)

KIND = "spasticity"
STRETCH = ("flexion", "extension")
#: The profile's joint-velocity limit [rad/s], for the torque bound of the damping terms.
VELOCITY_BOUND = 12.0
#: Largest distance from the rest angle inside the RE35 joint range [rad].
ANGLE_BOUND = 2.75


@dataclass(frozen=True, slots=True)
class SpasticityParams:
    """Parameters of λ-model spasticity (see the module docstring for the equation).

    Attributes:
        stretch_direction: ``"flexion"`` (s = +1) or ``"extension"`` (s = −1).
        rest_angle: φ_r, where the passive spring is relaxed [rad].
        passive_stiffness: K_p [N·m/rad], ≥ 0.
        passive_damping: B_p [N·m·s/rad], ≥ 0.
        threshold: λ, catch angle at zero stretch velocity [rad].
        velocity_sensitivity: μ [s], ≥ 0: the catch comes μ·ω [rad] earlier at ω [rad/s].
        reflex_stiffness: k [N·m/rad], ≥ 0 (0: no reflex, MAS 0).
        reflex_saturation: a_sat, activation at which the reflex saturates [rad], > 0.
        clasp_knife: enable the release r(φ).
        release_angle: where the release starts [rad] (with ``clasp_knife``).
        release_width: over which it completes [rad], > 0.
        release_fraction: reflex left after the release, in [0, 1].
        max_torque: T_max, the clamp on |T| [N·m], > 0.
    """

    stretch_direction: str = "flexion"
    rest_angle: float = 0.6
    passive_stiffness: float = 0.1
    passive_damping: float = 0.02
    threshold: float = 1.6
    velocity_sensitivity: float = 0.15
    reflex_stiffness: float = 0.0
    reflex_saturation: float = 0.3
    clasp_knife: bool = False
    release_angle: float = 1.8
    release_width: float = 0.1
    release_fraction: float = 0.3
    max_torque: float = 2.6

    def __post_init__(self) -> None:
        choice(KIND, "stretch_direction", self.stretch_direction, STRETCH)
        if not isinstance(self.clasp_knife, bool):
            raise ComponentError(f"{KIND}: clasp_knife must be true or false, got "
                                 f"{self.clasp_knife!r}")
        for name, unit, rule, ok in (
            ("rest_angle", "rad", "finite", True),
            ("passive_stiffness", "N·m/rad", "≥ 0", self.passive_stiffness >= 0),
            ("passive_damping", "N·m·s/rad", "≥ 0", self.passive_damping >= 0),
            ("threshold", "rad", "finite", True),
            ("velocity_sensitivity", "s", "≥ 0", self.velocity_sensitivity >= 0),
            ("reflex_stiffness", "N·m/rad", "≥ 0", self.reflex_stiffness >= 0),
            ("reflex_saturation", "rad", "> 0", self.reflex_saturation > 0),
            ("release_angle", "rad", "finite", True),
            ("release_width", "rad", "> 0", self.release_width > 0),
            ("release_fraction", "1", "in [0, 1]", 0 <= self.release_fraction <= 1),
            ("max_torque", "N·m", "> 0", self.max_torque > 0),
        ):
            object.__setattr__(self, name, number(KIND, name, getattr(self, name), unit, rule, ok))

    @property
    def sign(self) -> int:
        """s: +1 for a flexion stretch, −1 for an extension stretch."""
        return 1 if self.stretch_direction == "flexion" else -1

    def catch_angle(self, stretch_velocity: float) -> float:
        """λ* as a knee angle [rad] at stretch velocity ω [rad/s]: λ − s·μ·ω."""
        return self.threshold - self.sign * self.velocity_sensitivity * stretch_velocity


class SpasticityState(NamedTuple):
    """φ [rad] at this instant (the torque itself is a function of φ and φ̇)."""

    phi: float


def torque(params: SpasticityParams, phi: float, phi_dot: float) -> float:
    """T [N·m] at φ [rad] and φ̇ [rad/s]."""
    s = params.sign
    total = params.passive_stiffness * (phi - params.rest_angle)
    total += params.passive_damping * phi_dot
    k = params.reflex_stiffness
    if k > 0.0:
        activation = s * (phi - params.threshold) + params.velocity_sensitivity * s * phi_dot
        if activation > 0.0:
            sat = params.reflex_saturation
            if activation > sat:
                activation = sat
            release = 1.0
            if params.clasp_knife:
                release = 1.0 - (1.0 - params.release_fraction) * smoothstep(
                    s * (phi - params.release_angle) / params.release_width
                )
            total += s * k * release * activation
    limit = params.max_torque
    return limit if total > limit else -limit if total < -limit else total


def initial_state(params: SpasticityParams, phi: float, phi_dot: float) -> SpasticityState:
    return SpasticityState(phi)


def step(
    params: SpasticityParams,
    state: SpasticityState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[SpasticityState, float]:
    """T at the new φ [rad], φ̇ [rad/s]; φ̈ and dt [s] are not needed."""
    return SpasticityState(phi), torque(params, phi, phi_dot)


def peak_torque(params: SpasticityParams) -> float:
    """min(T_max, K_p·2.75 rad + B_p·12 rad/s + k·a_sat) [N·m]."""
    bound = (
        params.passive_stiffness * ANGLE_BOUND
        + params.passive_damping * VELOCITY_BOUND
        + params.reflex_stiffness * params.reflex_saturation
    )
    return min(params.max_torque, bound)


_FIELDS = (
    "stretch_direction", "rest_angle", "passive_stiffness", "passive_damping", "threshold",
    "velocity_sensitivity", "reflex_stiffness", "reflex_saturation", "clasp_knife",
    "release_angle", "release_width", "release_fraction", "max_torque",
)


def from_table(table: Mapping[str, Any]) -> SpasticityParams:
    """From TOML: the field names of :class:`SpasticityParams`."""
    check_keys(KIND, table, _FIELDS)
    return SpasticityParams(**dict(table))


def as_table(params: SpasticityParams) -> dict[str, Any]:
    return {name: getattr(params, name) for name in _FIELDS}


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=SpasticityParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="reflex_stiffness",
    stiffness=lambda p: p.passive_stiffness + p.reflex_stiffness,
    peak_torque=peak_torque,
)
