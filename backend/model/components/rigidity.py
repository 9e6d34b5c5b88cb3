"""``rigidity``: lead-pipe resistance, optionally with a cogwheel ratchet.

Parkinsonian lead-pipe rigidity is a resistance to passive movement that is nearly independent
of velocity and the same in both directions, through the whole range (Fung and Thompson 2002;
Xia and Rymer 2004). It is rendered as a rate-independent elasto-plastic (Prandtl) friction:

    T ← clamp(T + K·Δφ, ±L),   L = T_r · (1 − m·h),

with T_r [N·m] the rigidity torque and K [N·m/rad] the presliding stiffness. Near zero velocity
the element is a spring, so T passes through zero smoothly at a reversal over 2·T_r/K [rad]
and never chatters; in motion |T| = L regardless of speed.

**Cogwheel** (``cogwheel``): the level L is modulated by h ∈ [0, 1] with depth m ∈ [0, 1):

* ``"tremor"``: h = ½(1 − cos 2π·f·t), f the tremor frequency, 4–8 Hz (cogwheeling as a
  tremor superimposed on rigidity; Lance, Schwab and Peterson 1963);
* ``"detents"``: h = ½(1 − cos 2π·φ/p), detents every p [rad] of knee angle;
* ``"none"``: plain lead pipe.

Passivity: the stored energy is T²/(2K) ≥ 0; a falling level clips T and dissipates, a rising
one changes nothing until the knee moves, so ∫T·φ̇ dt ≥ −T(0)²/(2K) = 0 for any motion and any
modulation (docs/model.md). Pure; the state is (T, φ, t).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    check_keys,
    choice,
    number,
)

KIND = "rigidity"
COGWHEEL = ("none", "tremor", "detents")


@dataclass(frozen=True, slots=True)
class RigidityParams:
    """Parameters of lead-pipe and cogwheel rigidity.

    Attributes:
        torque: T_r, the resistance in motion [N·m], > 0.
        presliding_stiffness: K [N·m/rad], > 0.
        cogwheel: ``"none"``, ``"tremor"`` or ``"detents"``.
        modulation: m, the ratchet's depth, in [0, 1).
        tremor_frequency: f [Hz], in [4, 8] (``"tremor"``).
        detent_pitch: p, angle between detents [rad], > 0 (``"detents"``).
    """

    torque: float = 0.8
    presliding_stiffness: float = 40.0
    cogwheel: str = "none"
    modulation: float = 0.6
    tremor_frequency: float = 6.0
    detent_pitch: float = 0.12

    def __post_init__(self) -> None:
        choice(KIND, "cogwheel", self.cogwheel, COGWHEEL)
        for name, unit, rule, ok in (
            ("torque", "N·m", "> 0", self.torque > 0),
            ("presliding_stiffness", "N·m/rad", "> 0", self.presliding_stiffness > 0),
            ("modulation", "1", "in [0, 1)", 0 <= self.modulation < 1),
            ("tremor_frequency", "Hz", "in [4, 8]", 4 <= self.tremor_frequency <= 8),
            ("detent_pitch", "rad", "> 0", self.detent_pitch > 0),
        ):
            object.__setattr__(self, name, number(KIND, name, getattr(self, name), unit, rule, ok))


class RigidityState(NamedTuple):
    """The elasto-plastic torque T [N·m], φ [rad] and the component's own time t [s]."""

    torque: float
    phi: float
    time: float


def level(params: RigidityParams, phi: float, t: float) -> float:
    """L [N·m] at φ [rad] and time t [s]."""
    if params.cogwheel == "none":
        return params.torque
    if params.cogwheel == "tremor":
        h = 0.5 * (1.0 - math.cos(2.0 * math.pi * params.tremor_frequency * t))
    else:
        h = 0.5 * (1.0 - math.cos(2.0 * math.pi * phi / params.detent_pitch))
    return params.torque * (1.0 - params.modulation * h)


def initial_state(params: RigidityParams, phi: float, phi_dot: float) -> RigidityState:
    """Relaxed (T = 0) at φ [rad], t = 0."""
    return RigidityState(0.0, phi, 0.0)


def step(
    params: RigidityParams,
    state: RigidityState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[RigidityState, float]:
    """Advance by dt [s] to φ [rad]; returns the state and T [N·m]."""
    t = state.time + dt
    limit = level(params, phi, t)
    value = state.torque + params.presliding_stiffness * (phi - state.phi)
    value = limit if value > limit else -limit if value < -limit else value
    return RigidityState(value, phi, t), value


_FIELDS = ("torque", "presliding_stiffness", "cogwheel", "modulation", "tremor_frequency",
           "detent_pitch")


def from_table(table: Mapping[str, Any]) -> RigidityParams:
    """From TOML: the field names of :class:`RigidityParams`."""
    check_keys(KIND, table, _FIELDS)
    try:
        return RigidityParams(**dict(table))
    except TypeError as error:  # pragma: no cover - check_keys catches unknown names
        raise ComponentError(f"{KIND}: {error}") from None


def as_table(params: RigidityParams) -> dict[str, Any]:
    return {name: getattr(params, name) for name in _FIELDS}


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=RigidityParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="presliding_stiffness",
    stiffness=lambda p: p.presliding_stiffness,
    peak_torque=lambda p: p.torque,
)
