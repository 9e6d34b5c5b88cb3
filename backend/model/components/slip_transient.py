"""``slip_transient``: a decaying vibration at each slip onset (event-based haptics).

Following Kuchenbecker, Fiene and Niemeyer (IEEE TVCG 2006), a contact event is rendered as an
open-loop decaying sinusoid added to the model's torque. Here the event is the onset of a slip
of a ``trigger`` crepitus (or roughness) model, and

    T(t) = s · min(A·|v|, T_max) · e^(−t/τ) · sin(2π·f·t),   t = time since the onset [s],

with v the knee velocity at the onset [rad/s], s = sign(v), A [N·m·s/rad], τ [s], f [Hz] and
T_max [N·m]. f defaults to 90 Hz, inside the range of knee vibration modes (Ozmen et al., IEEE
TBME 2021: 115 ± 44 Hz healthy, 67 ± 10 Hz after a meniscal tear). A new onset restarts the
transient; after 10·τ it is zero.

The trigger is stepped inside this component with the same inputs as the component it follows,
so its onsets are the same (the model is deterministic); only the transient's torque is
presented. The onset is detected at the sample where the trigger's phase becomes slip, so the
transient starts within one period of the exact onset.

**Energy.** This is the one deliberately active element. Per event, the work it does on the
knee is bounded: |∫T·φ̇ dt| ≤ T_max·|φ̇|max·τ. At constant velocity the work is exactly
E = T_peak·|v|·ωτ²/(1 + ω²τ²) with ω = 2πf, taken *from* the wearer (s = sign(v) makes the first
lobe oppose the motion), so a model with its trigger stays net passive over a cycle
(docs/model.md). Its frequency must lie below both a sixth of the control rate and a quarter of
the current loop's bandwidth, checked by :func:`check_limits`. Pure; immutable.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from backend.model.components import crepitus, roughness
from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    DeviceLimits,
    check_keys,
    number,
)

KIND = "slip_transient"
TRIGGERS = {spec.kind: spec for spec in (crepitus.KIND_SPEC, roughness.KIND_SPEC)}
#: After this many decay times the transient is zero.
DECAY_SPAN = 10.0


@dataclass(frozen=True, slots=True)
class SlipTransientParams:
    """Parameters of the slip-onset transient.

    Attributes:
        trigger: the crepitus or roughness parameters whose slip onsets start a transient.
        amplitude: A, peak torque per unit onset velocity [N·m·s/rad], ≥ 0.
        decay: τ, decay time [s], in (0, 1].
        frequency: f [Hz], > 0 (60–120 Hz for knee vibration modes; default 90).
        max_torque: T_max, the cap on A·|v| [N·m], > 0.
    """

    trigger: crepitus.CrepitusParams | roughness.RoughnessParams
    amplitude: float = 0.2
    decay: float = 0.01
    frequency: float = 90.0
    max_torque: float = 0.3

    def __post_init__(self) -> None:
        if not isinstance(self.trigger, crepitus.CrepitusParams | roughness.RoughnessParams):
            raise ComponentError(
                f"{KIND}: trigger must be crepitus or roughness parameters, got {self.trigger!r}"
            )
        for name, unit, rule, ok in (
            ("amplitude", "N·m·s/rad", "≥ 0", self.amplitude >= 0),
            ("decay", "s", "in (0, 1]", 0 < self.decay <= 1),
            ("frequency", "Hz", "> 0", self.frequency > 0),
            ("max_torque", "N·m", "> 0", self.max_torque > 0),
        ):
            object.__setattr__(self, name, number(KIND, name, getattr(self, name), unit, rule, ok))

    @property
    def trigger_kind(self) -> str:
        is_crepitus = isinstance(self.trigger, crepitus.CrepitusParams)
        return crepitus.KIND if is_crepitus else roughness.KIND


class SlipTransientState(NamedTuple):
    """The trigger's state, whether it was slipping, the time since the last onset [s]
    (inf before the first) and the signed peak s·min(A·|v|, T_max) [N·m] of the transient."""

    trigger: Any
    slipping: bool
    age: float
    peak: float


def initial_state(params: SlipTransientParams, phi: float, phi_dot: float) -> SlipTransientState:
    """The trigger at rest, no transient running (T = 0)."""
    spec = TRIGGERS[params.trigger_kind]
    trigger = spec.initial_state(params.trigger, phi, phi_dot)
    return SlipTransientState(trigger, False, math.inf, 0.0)


def step(
    params: SlipTransientParams,
    state: SlipTransientState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[SlipTransientState, float]:
    """One period dt [s]; returns the state and the transient torque T [N·m]."""
    spec = TRIGGERS[params.trigger_kind]
    trigger, _ = spec.step(params.trigger, state.trigger, phi, phi_dot, phi_ddot, dt)
    return step_following(params, state, trigger, phi, phi_dot, phi_ddot, dt)


def step_following(
    params: SlipTransientParams,
    state: SlipTransientState,
    trigger: Any,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[SlipTransientState, float]:
    """As :func:`step`, given the trigger's new state (stepped by an equal component of the
    same render model, so the trigger is not stepped twice). Same result as :func:`step`."""
    spec = TRIGGERS[params.trigger_kind]
    assert spec.theta_phase is not None
    slipping = spec.theta_phase(trigger)[1] == 0
    if slipping and not state.slipping:
        size = params.amplitude * abs(phi_dot)
        size = params.max_torque if size > params.max_torque else size
        return SlipTransientState(trigger, True, 0.0, size if phi_dot >= 0 else -size), 0.0
    age = state.age + dt
    if age >= DECAY_SPAN * params.decay:
        return SlipTransientState(trigger, slipping, math.inf, 0.0), 0.0
    torque = state.peak * math.exp(-age / params.decay) * math.sin(
        2.0 * math.pi * params.frequency * age
    )
    return SlipTransientState(trigger, slipping, age, state.peak), torque


def energy_per_event(params: SlipTransientParams, velocity: float) -> float:
    """Work taken from the wearer by one transient at constant velocity v [rad/s] [J]:
    T_peak·|v|·ωτ²/(1 + ω²τ²) (≥ 0); its magnitude bound for any motion is T_max·|v|max·τ."""
    peak = min(params.amplitude * abs(velocity), params.max_torque)
    omega_tau = 2.0 * math.pi * params.frequency * params.decay
    return peak * abs(velocity) * params.decay * omega_tau / (1.0 + omega_tau * omega_tau)


def check_limits(params: SlipTransientParams, limits: DeviceLimits, dt: float) -> None:
    """f < 1/(6·dt) (six samples per cycle) and f ≤ bandwidth/4 (≥ 97 % of the amplitude
    through the first-order current loop)."""
    nyquist = 1.0 / (6.0 * dt)
    if params.frequency > nyquist:
        raise ComponentError(
            f"{KIND}: frequency [Hz] must be ≤ 1/(6·dt) = {nyquist:g} Hz at dt = {dt:g} s, "
            f"got {params.frequency!r}"
        )
    band = limits.current_bandwidth_hz / 4.0
    if params.frequency > band:
        raise ComponentError(
            f"{KIND}: frequency [Hz] must be ≤ a quarter of the current bandwidth "
            f"({band:g} Hz), got {params.frequency!r}"
        )


def from_table(table: Mapping[str, Any]) -> SlipTransientParams:
    """From TOML: trigger = {kind = "crepitus" | "roughness", ...} (or the name of an earlier
    component, resolved by the render-model loader), amplitude, decay, frequency, max_torque."""
    check_keys(KIND, table, ("trigger", "amplitude", "decay", "frequency", "max_torque"))
    trigger = table.get("trigger")
    if not isinstance(trigger, Mapping) or trigger.get("kind") not in TRIGGERS:
        raise ComponentError(
            f"{KIND}: trigger must name an earlier crepitus or roughness component, or be a "
            f"table with kind = 'crepitus' or 'roughness', got {trigger!r}"
        )
    body = {k: v for k, v in trigger.items() if k not in ("kind", "name")}
    spec = TRIGGERS[str(trigger["kind"])]
    return SlipTransientParams(
        trigger=spec.from_table(body),
        amplitude=table.get("amplitude", 0.2),
        decay=table.get("decay", 0.01),
        frequency=table.get("frequency", 90.0),
        max_torque=table.get("max_torque", 0.3),
    )


def as_table(params: SlipTransientParams) -> dict[str, Any]:
    """The parameters as :func:`from_table` reads them, the trigger inline."""
    spec = TRIGGERS[params.trigger_kind]
    return {
        "trigger": {"kind": params.trigger_kind, **spec.as_table(params.trigger)},
        "amplitude": params.amplitude,
        "decay": params.decay,
        "frequency": params.frequency,
        "max_torque": params.max_torque,
    }


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=SlipTransientParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="amplitude",
    stiffness=lambda p: 0.0,
    peak_torque=lambda p: p.max_torque,
    check_limits=check_limits,
    follows=lambda p: (p.trigger_kind, p.trigger),
    step_following=step_following,
)
