"""``roughness``: spatially irregular crepitus, the stick-slip model with T_smax varying over angle.

Real crepitus recurs at the same joint angles (Teague et al., IEEE TBME 2016: ICC 0.94 between
sessions), so the irregularity is a function of the knee angle, not of time:

    T_smax(φ) = T_smax · (1 + depth · p(φ)),   and optionally   T_k(φ) = T_k · (1 + depth · p(φ)),

with p a seeded, band-limited profile over angle, max |p| = 1:

    p(φ) ∝ Σ_{i=1..12} a_i · sin(2π·f_i·φ + ϕ_i),   f_i ∈ [grains/4, grains] cycles/rad,

amplitudes a_i ∈ [0.5, 1] and phases ϕ_i drawn from ``numpy.random.default_rng(seed)``. The
same seed gives the same grinding at the same angles every time. The profile is tabulated at
construction (32 samples per shortest wavelength over ``profile_range``, held at the ends), so
a step is one table look-up and one :func:`backend.model.stick_slip.step`.

Passivity: T_smax(φ) only moves the instant at which a stick breaks. A spring already loaded
beyond a new, lower limit is released into a slip (its energy dissipated), never pushed back,
so the paper model's energy argument holds (docs/model.md). Pure; immutable.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.model import stick_slip
from backend.model.components.base import (
    ComponentError,
    ComponentKind,
    check_keys,
    number,
)
from backend.model.components.crepitus import stick_slip_from_table
from backend.model.params import PAPER_BEST, SYMBOLS, StickSlipParams
from backend.model.stick_slip import StickSlipState

KIND = "roughness"
_TERMS = 12
_SAMPLES_PER_WAVELENGTH = 32
MAX_GRAINS_PER_RADIAN = 100.0


@dataclass(frozen=True, slots=True)
class RoughnessParams:
    """Parameters of angle-modulated crepitus.

    Attributes:
        model: J [kg·m²], k_r [N·m/rad], T_k [N·m], T_smax [N·m] before modulation.
        grains_per_radian: the profile's highest spatial frequency [cycles/rad], in (0, 100].
        depth: relative modulation of T_smax, in [0, 1); without ``modulate_kinetic`` it must
            keep T_smax·(1 − depth) > T_k.
        seed: the profile's seed, an integer ≥ 0.
        modulate_kinetic: also modulate T_k by the same factor.
        profile_range: (φ_start, φ_end) [rad] over which the profile is tabulated.
    """

    model: StickSlipParams = PAPER_BEST
    grains_per_radian: float = 8.0
    depth: float = 0.4
    seed: int = 0
    modulate_kinetic: bool = False
    profile_range: tuple[float, float] = (-0.6, 2.6)
    table: tuple[StickSlipParams, ...] = field(init=False, repr=False, compare=False)
    origin: float = field(init=False, repr=False, compare=False)
    inverse_spacing: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, StickSlipParams):
            raise ComponentError(f"{KIND}: model must be StickSlipParams, got {self.model!r}")
        grains = number(KIND, "grains_per_radian", self.grains_per_radian, "cycles/rad",
                        f"in (0, {MAX_GRAINS_PER_RADIAN:g}]",
                        0 < self.grains_per_radian <= MAX_GRAINS_PER_RADIAN)
        depth = number(KIND, "depth", self.depth, "1 (fraction of T_smax)", "in [0, 1)",
                       0 <= self.depth < 1)
        if not self.modulate_kinetic:
            bound = 1.0 - self.model.kinetic_torque / self.model.max_static_torque
            if depth >= bound:
                raise ComponentError(
                    f"{KIND}: depth [1] must be < 1 − T_k/T_smax = {bound:.4g} so that "
                    f"T_smax·(1 − depth) stays above T_k, got {depth!r}"
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ComponentError(f"{KIND}: seed must be an integer ≥ 0, got {self.seed!r}")
        if not isinstance(self.modulate_kinetic, bool):
            raise ComponentError(
                f"{KIND}: modulate_kinetic must be true or false, got {self.modulate_kinetic!r}"
            )
        lo = number(KIND, "profile_range[0]", self.profile_range[0], "rad", "finite")
        hi = number(KIND, "profile_range[1]", self.profile_range[1], "rad", "> profile_range[0]",
                    self.profile_range[1] > lo and self.profile_range[1] - lo <= 10.0)
        object.__setattr__(self, "grains_per_radian", grains)
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "profile_range", (lo, hi))
        spacing = 1.0 / (grains * _SAMPLES_PER_WAVELENGTH)
        angles = np.arange(lo, hi + spacing, spacing)
        factors = 1.0 + depth * profile(self.seed, grains, angles)
        base = self.model
        table = tuple(
            StickSlipParams(
                base.inertia,
                base.rotary_stiffness,
                base.kinetic_torque * f if self.modulate_kinetic else base.kinetic_torque,
                base.max_static_torque * f,
            )
            for f in factors.tolist()
        )
        object.__setattr__(self, "table", table)
        object.__setattr__(self, "origin", lo)
        object.__setattr__(self, "inverse_spacing", 1.0 / spacing)

    def at(self, phi: float) -> StickSlipParams:
        """The modulated parameters at knee angle φ [rad] (held at the profile's ends)."""
        index = round((phi - self.origin) * self.inverse_spacing)
        last = len(self.table) - 1
        return self.table[0 if index < 0 else last if index > last else index]


def profile(seed: int, grains: float, angles: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """The seeded band-limited profile p(φ) at ``angles`` [rad], scaled to max |p| = 1 there."""
    rng = np.random.default_rng(seed)
    frequencies = rng.uniform(grains / 4.0, grains, _TERMS)
    amplitudes = rng.uniform(0.5, 1.0, _TERMS)
    phases = rng.uniform(0.0, 2.0 * math.pi, _TERMS)
    values = np.sin(2.0 * math.pi * np.outer(angles, frequencies) + phases) @ amplitudes
    peak = float(np.max(np.abs(values)))
    return np.asarray(values / peak if peak > 0 else values, dtype=np.float64)


def initial_state(params: RoughnessParams, phi: float, phi_dot: float) -> StickSlipState:
    """Stuck, spring relaxed (T = 0)."""
    return stick_slip.initial_state(phi, phi_dot)


def step(
    params: RoughnessParams,
    state: StickSlipState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[StickSlipState, float]:
    """One period dt [s]: the stick-slip step with the parameters at the new φ [rad]."""
    return stick_slip.step(params.at(phi), state, phi, phi_dot, phi_ddot, dt)


def from_table(table: Mapping[str, Any]) -> RoughnessParams:
    """From TOML: J, k_r, T_k, T_smax, grains_per_radian, depth, seed, modulate_kinetic,
    profile_range = [start, end]."""
    check_keys(KIND, table, (*SYMBOLS, "grains_per_radian", "depth", "seed",
                             "modulate_kinetic", "profile_range"))
    span = table.get("profile_range", (-0.6, 2.6))
    if not isinstance(span, list | tuple) or len(span) != 2:
        raise ComponentError(f"{KIND}: profile_range must be [start, end] in rad, got {span!r}")
    return RoughnessParams(
        model=stick_slip_from_table(KIND, table, PAPER_BEST),
        grains_per_radian=table.get("grains_per_radian", 8.0),
        depth=table.get("depth", 0.4),
        seed=table.get("seed", 0),
        modulate_kinetic=table.get("modulate_kinetic", False),
        profile_range=(span[0], span[1]),
    )


def as_table(params: RoughnessParams) -> dict[str, Any]:
    """The parameters as :func:`from_table` reads them."""
    return {
        **params.model.as_symbols(),
        "grains_per_radian": params.grains_per_radian,
        "depth": params.depth,
        "seed": params.seed,
        "modulate_kinetic": params.modulate_kinetic,
        "profile_range": list(params.profile_range),
    }


KIND_SPEC: ComponentKind = ComponentKind(
    kind=KIND,
    params_type=RoughnessParams,
    from_table=from_table,
    as_table=as_table,
    initial_state=initial_state,
    step=step,
    stiffness_parameter="k_r",
    stiffness=lambda p: p.model.rotary_stiffness,
    peak_torque=lambda p: p.model.max_static_torque * (1.0 + p.depth),
    theta_phase=lambda s: (s.theta, int(s.phase)),
)
