"""``crepitus``: the paper's stick-slip model, acting in a window of knee angle and a direction.

The presented torque is the stick-slip torque (``backend/model/stick_slip.py``, eqs. 1–8) times
a gate w = g(φ)·d(φ̇) ∈ [0, 1]:

* g(φ), the **window** [φ_lo, φ_hi] [rad]: 0 outside, 1 inside, with C¹ smoothstep edges of
  width ``taper`` [rad] inside the window, so no torque steps at the edges;
* d(φ̇), the **direction**: 1 for ``"both"``; for ``"flexion"`` a smoothstep from 0 at φ̇ = 0 to 1
  at φ̇ = ``direction_velocity`` [rad/s] (+ φ̇ is flexion), mirrored for ``"extension"``.

The gate is passive by construction: the stick-slip object is driven not by φ but by a gated
shaft angle ψ with ψ̇ = w·φ̇ (a variable gear between knee and object), and the knee feels w·T.
The power into the knee is then w·T·φ̇ = T·ψ̇, exactly the stick-slip model's own power, so
the paper model's passivity carries over (docs/model.md). Outside the window the object holds
its spring (ψ stops) and the knee feels nothing; back inside, the torque returns smoothly.

Separate parameters per direction: with ``direction = "both"`` and ``extension`` given, two
objects are rendered, ``model`` gated to flexion and ``extension`` gated to extension.

Without a window, in both directions and with one parameter set, ψ = φ and the step is
exactly :func:`backend.model.stick_slip.step`: that is the paper's crepitus-only path.

Pure; states are immutable and may be shared.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from backend.model import stick_slip
from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    check_keys,
    choice,
    number,
    smoothstep,
)
from backend.model.params import PAPER_BEST, SYMBOLS, StickSlipParams
from backend.model.stick_slip import StickSlipState

KIND = "crepitus"
DIRECTIONS = ("both", "flexion", "extension")
_SIGN = {"both": 0, "flexion": 1, "extension": -1}


def stick_slip_from_table(kind: str, table: Mapping[str, Any], base: StickSlipParams) -> (
    StickSlipParams
):
    """StickSlipParams from the symbols J, k_r, T_k, T_smax in ``table`` (missing: ``base``)."""
    values = base.as_symbols()
    for symbol in SYMBOLS:
        if symbol in table:
            values[symbol] = table[symbol]
    try:
        return StickSlipParams.from_symbols(values)
    except ValueError as error:
        raise ComponentError(f"{kind}: {error}") from None


@dataclass(frozen=True, slots=True)
class CrepitusParams:
    """Parameters of a windowed, directional crepitus.

    Attributes:
        model: J [kg·m²], k_r [N·m/rad], T_k [N·m], T_smax [N·m] of the paper's model.
        window: (φ_lo, φ_hi) [rad], the range of knee angle where it acts; None = everywhere.
        taper: width of the smooth edges inside the window [rad], > 0, ≤ half the window.
        direction: ``"both"``, ``"flexion"`` (φ̇ > 0) or ``"extension"`` (φ̇ < 0).
        direction_velocity: velocity over which the direction gate opens [rad/s], > 0.
        extension: separate parameters for extension (only with ``direction = "both"``).
    """

    model: StickSlipParams = PAPER_BEST
    window: tuple[float, float] | None = None
    taper: float = 0.1
    direction: str = "both"
    direction_velocity: float = 0.05
    extension: StickSlipParams | None = None
    channels: tuple[tuple[StickSlipParams, int], ...] = field(
        init=False, repr=False, compare=False
    )
    plain: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, StickSlipParams):
            raise ComponentError(f"{KIND}: model must be StickSlipParams, got {self.model!r}")
        choice(KIND, "direction", self.direction, DIRECTIONS)
        number(KIND, "direction_velocity", self.direction_velocity, "rad/s", "> 0",
               self.direction_velocity > 0)
        taper = number(KIND, "taper", self.taper, "rad", "> 0", self.taper > 0)
        object.__setattr__(self, "taper", taper)
        if self.window is not None:
            if len(self.window) != 2:
                raise ComponentError(
                    f"{KIND}: window must be [φ_lo, φ_hi] in rad, got {self.window!r}"
                )
            lo = number(KIND, "window[0] (φ_lo)", self.window[0], "rad", "finite")
            hi = number(KIND, "window[1] (φ_hi)", self.window[1], "rad", "> φ_lo",
                        self.window[1] > lo)
            if 2 * taper > hi - lo:
                raise ComponentError(
                    f"{KIND}: taper [rad] must be ≤ half the window ({(hi - lo) / 2:g} rad), "
                    f"got {taper!r}"
                )
            object.__setattr__(self, "window", (lo, hi))
        if self.extension is not None:
            if not isinstance(self.extension, StickSlipParams):
                raise ComponentError(f"{KIND}: extension must be J, k_r, T_k, T_smax values")
            if self.direction != "both":
                raise ComponentError(
                    f"{KIND}: extension parameters need direction = 'both', "
                    f"got direction = {self.direction!r}"
                )
            channels: tuple[tuple[StickSlipParams, int], ...] = (
                (self.model, 1), (self.extension, -1)
            )
        else:
            channels = ((self.model, _SIGN[self.direction]),)
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "plain", self.window is None and channels[0][1] == 0)


class CrepitusState(NamedTuple):
    """φ [rad] at this instant and one stick-slip state per object; each object's ``phi`` is
    its gated shaft angle ψ [rad]. (The plain path's state is a bare StickSlipState.)"""

    phi: float
    channels: tuple[StickSlipState, ...]


def window_weight(params: CrepitusParams, phi: float) -> float:
    """g(φ) ∈ [0, 1]: 0 outside the window, smooth edges of width ``taper`` inside."""
    window = params.window
    if window is None:
        return 1.0
    lo, hi = window
    if phi <= lo or phi >= hi:
        return 0.0
    taper = params.taper
    return smoothstep((phi - lo) / taper) * smoothstep((hi - phi) / taper)


def direction_weight(sign: int, phi_dot: float, velocity: float) -> float:
    """d(φ̇): 1 for sign 0 (both), else a smoothstep opening over ``velocity`` [rad/s]."""
    if sign == 0:
        return 1.0
    return smoothstep(sign * phi_dot / velocity)


def initial_state(
    params: CrepitusParams, phi: float, phi_dot: float
) -> CrepitusState | StickSlipState:
    """Every object stuck with its spring relaxed (T = 0), ψ = φ [rad]. On the plain path the
    state is the paper model's own :class:`StickSlipState`."""
    if params.plain:
        return stick_slip.initial_state(phi, 0.0)
    return CrepitusState(
        phi, tuple(stick_slip.initial_state(phi, 0.0) for _ in params.channels)
    )


def step(
    params: CrepitusParams,
    state: CrepitusState | StickSlipState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[CrepitusState | StickSlipState, float]:
    """Advance by one period dt [s] to φ [rad], φ̇ [rad/s], φ̈ [rad/s²]; returns (state, T [N·m])."""
    if isinstance(state, StickSlipState):  # the plain path: the paper model itself
        return stick_slip.step(params.model, state, phi, phi_dot, phi_ddot, dt)
    g_mid = window_weight(params, 0.5 * (state.phi + phi))
    g_end = window_weight(params, phi)
    dphi = phi - state.phi
    total = 0.0
    new_channels = []
    for (model, sign), channel in zip(params.channels, state.channels, strict=True):
        d = direction_weight(sign, phi_dot, params.direction_velocity)
        w_end = g_end * d
        psi = channel.phi + g_mid * d * dphi
        new, torque = stick_slip.step(model, channel, psi, w_end * phi_dot, w_end * phi_ddot, dt)
        new_channels.append(new)
        total += w_end * torque
    return CrepitusState(phi, tuple(new_channels)), total


def from_table(table: Mapping[str, Any]) -> CrepitusParams:
    """From TOML: J, k_r, T_k, T_smax (default: the paper's best), window = [lo, hi], taper,
    direction, direction_velocity, and an ``extension`` table of symbols."""
    check_keys(KIND, table, (*SYMBOLS, "window", "taper", "direction", "direction_velocity",
                             "extension"))
    model = stick_slip_from_table(KIND, table, PAPER_BEST)
    extension = None
    if "extension" in table:
        ext = table["extension"]
        if not isinstance(ext, Mapping):
            raise ComponentError(f"{KIND}: extension must be a table of J, k_r, T_k, T_smax")
        check_keys(f"{KIND}.extension", ext, tuple(SYMBOLS))
        extension = stick_slip_from_table(f"{KIND}.extension", ext, model)
    window = table.get("window")
    if window is not None:
        if not isinstance(window, list | tuple) or len(window) != 2:
            raise ComponentError(f"{KIND}: window must be [φ_lo, φ_hi] in rad, got {window!r}")
        window = (window[0], window[1])
    return CrepitusParams(
        model=model,
        window=window,
        taper=table.get("taper", 0.1),
        direction=table.get("direction", "both"),
        direction_velocity=table.get("direction_velocity", 0.05),
        extension=extension,
    )


def as_table(params: CrepitusParams) -> dict[str, Any]:
    """The parameters as :func:`from_table` reads them."""
    out: dict[str, Any] = dict(params.model.as_symbols())
    if params.window is not None:
        out["window"] = list(params.window)
    out["taper"] = params.taper
    out["direction"] = params.direction
    out["direction_velocity"] = params.direction_velocity
    if params.extension is not None:
        out["extension"] = params.extension.as_symbols()
    return out


def theta_phase(state: CrepitusState | StickSlipState) -> tuple[float, int]:
    """θ [rad] and phase of the first object."""
    first = state if isinstance(state, StickSlipState) else state.channels[0]
    return first.theta, int(first.phase)


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=CrepitusParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="k_r",
    stiffness=lambda p: max(m.rotary_stiffness for m, _ in p.channels),
    peak_torque=lambda p: max(m.max_static_torque for m, _ in p.channels),
    theta_phase=theta_phase,
)
