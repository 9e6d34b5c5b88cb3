"""A render model: an ordered list of rendering components whose torques sum.

It is what a trial renders. The step has the stick-slip step's signature and units,

    step(model, state, φ [rad], φ̇ [rad/s], φ̈ [rad/s²], dt [s]) → (state, T [N·m]),

so the 1 kHz controller calls it per tick exactly as it calls :func:`stick_slip.step`; the new
state also carries each component's own torque (``state.torques``) for the trace. Today's
crepitus-only path is :func:`from_stick_slip`, a one-component model whose step is exactly the
paper model's.

A model is written as TOML ``[[component]]`` tables, each with ``kind``, an optional ``name``
(default: the kind, then ``kind_2``, ``kind_3`` … when a kind repeats) and its parameters;
:meth:`RenderModel.as_dict` gives the same form for storage. :func:`validate` checks a model
against the device (torque limit, joint range, current bandwidth) and the sampled-spring
passivity bound at a control period. Pure: no clock, no I/O; immutable and shareable.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final, NamedTuple

from backend.model.components import KINDS, ComponentError, ComponentKind, DeviceLimits
from backend.model.components.base import RE35_LIMITS
from backend.model.components.crepitus import CrepitusParams
from backend.model.params import StickSlipParams

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
#: Keys allowed at the top of a model file besides the ``component`` tables.
DOCUMENT_KEYS: Final = ("name", "description", "sources")
#: Component names whose torque column ``torque_<name>`` would be a trace column.
RESERVED_NAMES: Final = ("commanded",)


class RenderModelError(ValueError):
    """A render model is invalid; the message says which component and field, and why."""


@dataclass(frozen=True, slots=True)
class Component:
    """One component of a model: its unique ``name``, its ``kind`` and its parameters."""

    name: str
    kind: str
    params: Any

    def __post_init__(self) -> None:
        spec = KINDS.get(self.kind)
        if spec is None:
            raise RenderModelError(
                f"component {self.name!r}: unknown kind {self.kind!r} "
                f"(accepted: {', '.join(KINDS)})"
            )
        if not isinstance(self.params, spec.params_type):
            raise RenderModelError(
                f"component {self.name!r}: params must be {spec.params_type.__name__}"
            )
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise RenderModelError(
                f"component name must be lower-case letters, digits and '_', starting with a "
                f"letter, at most 40 characters, got {self.name!r}"
            )
        if self.name in RESERVED_NAMES:
            raise RenderModelError(
                f"component name {self.name!r} is reserved: its torque column "
                f"torque_{self.name} is a trace column; choose another name"
            )

    @property
    def spec(self) -> ComponentKind:
        return KINDS[self.kind]

    @property
    def column(self) -> str:
        """The trace column of this component's torque: ``torque_<name>``."""
        return f"torque_{self.name}"


class RenderState(NamedTuple):
    """Each component's state and its torque T_i [N·m] at this instant, in model order."""

    states: tuple[Any, ...]
    torques: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class RenderModel:
    """An ordered, non-empty tuple of uniquely named components; T = Σ T_i.

    Attributes:
        components: the components in order.
        name: the model's label, e.g. the preset it was read from (``name`` of its document);
            not part of its physics, so two models differing only by name are equal.
    """

    components: tuple[Component, ...]
    name: str | None = field(default=None, compare=False)
    steps: tuple[tuple[Any, Any, int], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        components = tuple(self.components)
        if not components:
            raise RenderModelError("a render model needs at least one [[component]]")
        names = [c.name for c in components]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise RenderModelError(
                f"component names must be unique, repeated: {', '.join(repeated)}"
            )
        object.__setattr__(self, "components", components)
        steps: list[tuple[Any, Any, int]] = []
        for index, c in enumerate(components):
            shared = _followed(c, components[:index])
            if shared < 0:
                steps.append((c.spec.step, c.params, -1))
            else:
                steps.append((c.spec.step_following, c.params, shared))
        object.__setattr__(self, "steps", tuple(steps))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.components)

    @property
    def columns(self) -> tuple[str, ...]:
        """Per-component torque columns for the trace, in model order."""
        return tuple(c.column for c in self.components)

    def peak_torque(self) -> float:
        """Σ of the components' torque bounds [N·m]: a bound on |T|."""
        return sum(c.spec.peak_torque(c.params) for c in self.components)

    def stiffness(self) -> float:
        """Σ of the components' largest stiffness [N·m/rad]."""
        return sum(c.spec.stiffness(c.params) for c in self.components)

    def as_dict(self) -> dict[str, Any]:
        """``{"component": [{"kind", "name", parameters…}, …]}`` (and the model's ``name`` if
        it has one), what :func:`from_dict` reads."""
        out: dict[str, Any] = {
            "component": [
                {"kind": c.kind, "name": c.name, **c.spec.as_table(c.params)}
                for c in self.components
            ]
        }
        if self.name is not None:
            out["name"] = self.name
        return out


def initial_state(model: RenderModel, phi: float = 0.0, phi_dot: float = 0.0) -> RenderState:
    """Every component at rest (T = 0) at φ [rad], φ̇ [rad/s]."""
    states = tuple(c.spec.initial_state(c.params, phi, phi_dot) for c in model.components)
    return RenderState(states, (0.0,) * len(states))


def step(
    model: RenderModel,
    state: RenderState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[RenderState, float]:
    """Advance every component by one period; returns the state and T = Σ T_i [N·m].

    Same arguments and units as :func:`backend.model.stick_slip.step`: φ [rad], φ̇ [rad/s] and
    φ̈ [rad/s²] at the end of the period dt [s] (> 0).
    """
    if len(model.steps) == 1:
        fn, params, _ = model.steps[0]
        new, torque = fn(params, state.states[0], phi, phi_dot, phi_ddot, dt)
        return RenderState((new,), (torque,)), torque
    states: list[Any] = []
    torques = []
    total = 0.0
    for (fn, params, shared), sub in zip(model.steps, state.states, strict=True):
        if shared < 0:
            new, torque = fn(params, sub, phi, phi_dot, phi_ddot, dt)
        else:  # follows an earlier, equal component: reuse its new state
            new, torque = fn(params, sub, states[shared], phi, phi_dot, phi_ddot, dt)
        states.append(new)
        torques.append(torque)
        total += torque
    return RenderState(tuple(states), tuple(torques)), total


def _followed(component: Component, earlier: tuple[Component, ...]) -> int:
    """Index of an earlier component equal to the one ``component`` steps inside itself, or −1."""
    spec = component.spec
    if spec.follows is None or spec.step_following is None:
        return -1
    kind, params = spec.follows(component.params)
    for index, other in enumerate(earlier):
        if other.kind == kind and other.params == params:
            return index
    return -1


def theta_phase(model: RenderModel, state: RenderState) -> tuple[float, int]:
    """θ [rad] and phase (1 stick, 0 slip) of the first stick-slip component; (0, 1) if none."""
    for component, sub in zip(model.components, state.states, strict=True):
        view = component.spec.theta_phase
        if view is not None:
            return view(sub)
    return 0.0, 1


def paper_params(model: RenderModel) -> StickSlipParams | None:
    """The paper model's parameters if ``model`` is exactly the paper's crepitus (one crepitus
    component over the whole range, both directions, one parameter set), else None.

    Such a model renders as :func:`backend.model.stick_slip.step` does, so a device whose
    firmware runs the paper model may render it from these parameters.
    """
    if len(model.components) != 1:
        return None
    params = model.components[0].params
    if isinstance(params, CrepitusParams) and params.plain:
        return params.model
    return None


def from_stick_slip(params: StickSlipParams, name: str = "crepitus") -> RenderModel:
    """The paper's crepitus-only path as a one-component model (same torque, bit for bit)."""
    return RenderModel((Component(name, "crepitus", CrepitusParams(model=params)),))


def from_dict(data: Mapping[str, Any]) -> RenderModel:
    """A model from its dict form (a parsed TOML document or :meth:`RenderModel.as_dict`)."""
    unknown = sorted(set(data) - {"component", *DOCUMENT_KEYS})
    if unknown:
        raise RenderModelError(
            f"render model: unknown key {', '.join(unknown)} "
            f"(accepted: component, {', '.join(DOCUMENT_KEYS)})"
        )
    tables = data.get("component")
    if not isinstance(tables, Sequence) or isinstance(tables, str) or not tables:
        raise RenderModelError(
            "render model: needs at least one [[component]] table with a kind "
            f"({', '.join(KINDS)})"
        )
    components: list[Component] = []
    counts: dict[str, int] = {}
    explicit = {t.get("name") for t in tables if isinstance(t, Mapping)}
    for index, table in enumerate(tables, start=1):
        where = f"component {index}"
        if not isinstance(table, Mapping):
            raise RenderModelError(f"{where}: must be a table with a kind, got {table!r}")
        kind = table.get("kind")
        if not isinstance(kind, str) or kind not in KINDS:
            raise RenderModelError(
                f"{where}: kind must be one of {', '.join(KINDS)}, got {kind!r}"
            )
        name = table.get("name")
        if name is None:
            counts[kind] = counts.get(kind, 0) + 1
            name = kind if counts[kind] == 1 else f"{kind}_{counts[kind]}"
            while name in explicit or any(c.name == name for c in components):
                counts[kind] += 1
                name = f"{kind}_{counts[kind]}"
        body = {k: v for k, v in table.items() if k not in ("kind", "name")}
        trigger = body.get("trigger")
        if isinstance(trigger, str):
            body["trigger"] = _resolve_trigger(where, trigger, components)
        try:
            params = KINDS[kind].from_table(body)
            components.append(Component(str(name), kind, params))
        except (ComponentError, RenderModelError) as error:
            raise RenderModelError(f"{where} ({name}): {error}") from None
        except TypeError as error:
            raise RenderModelError(f"{where} ({name}): {kind}: {error}") from None
    label = data.get("name")
    return RenderModel(tuple(components), name=label if isinstance(label, str) else None)


def from_toml(text: str) -> RenderModel:
    """A model from TOML text of ``[[component]]`` tables."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise RenderModelError(f"render model: not valid TOML: {error}") from None
    return from_dict(data)


def _resolve_trigger(where: str, name: str, earlier: list[Component]) -> dict[str, Any]:
    for component in earlier:
        if component.name == name and component.kind in ("crepitus", "roughness"):
            return {"kind": component.kind, **component.spec.as_table(component.params)}
    choices = [c.name for c in earlier if c.kind in ("crepitus", "roughness")]
    raise RenderModelError(
        f"{where}: trigger {name!r} is not an earlier crepitus or roughness component "
        f"(available: {', '.join(choices) or 'none'})"
    )


def validate(model: RenderModel, dt: float, limits: DeviceLimits = RE35_LIMITS) -> None:
    """Refuse a model the device cannot render at control period dt [s].

    * each component's own limits (joint range, frequency against the period and bandwidth);
    * the torque bound Σ|T_i|max ≤ the presentable torque (limit minus compensation);
    * the sampled-spring passivity bound (Colgate and Schenkel 1997): a virtual stiffness K
      sampled every T seconds is passive only if the physical damping b > K·T/2. K is the sum of
      the components' largest stiffness, b = ``limits.physical_damping``.

    Raises:
        RenderModelError: naming the component and the parameter, with the accepted range.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise RenderModelError(f"control period dt must be > 0 s, got {dt!r}")
    for c in model.components:
        check = c.spec.check_limits
        if check is not None:
            try:
                check(c.params, limits, dt)
            except ComponentError as error:
                raise RenderModelError(f"component {c.name!r}: {error}") from None
    presentable = limits.presentable_torque
    peaks = {c.name: c.spec.peak_torque(c.params) for c in model.components}
    for c in model.components:
        if peaks[c.name] > presentable:
            raise RenderModelError(
                f"component {c.name!r} ({c.kind}): its peak torque {peaks[c.name]:.3g} N·m "
                f"exceeds what the device can present, {presentable:.3g} N·m "
                f"(torque limit {limits.torque_limit:.3g} N·m minus "
                f"{limits.compensation_headroom:.3g} N·m for friction compensation)"
            )
    if sum(peaks.values()) > presentable:
        parts = ", ".join(f"{name} {peak:.3g}" for name, peak in peaks.items())
        raise RenderModelError(
            f"render model: the components' peak torques sum to {sum(peaks.values()):.3g} N·m "
            f"({parts}), more than the device can present, {presentable:.3g} N·m"
        )
    stiffness = {c.name: c.spec.stiffness(c.params) for c in model.components}
    total = sum(stiffness.values())
    need = total * dt / 2.0
    if need >= limits.physical_damping:
        worst = max(model.components, key=lambda c: stiffness[c.name])
        allowed = 2.0 * limits.physical_damping / dt
        raise RenderModelError(
            f"component {worst.name!r} ({worst.kind}): {worst.spec.stiffness_parameter} is too "
            f"stiff for dt = {dt:g} s: the model's stiffness K = {total:.4g} N·m/rad needs "
            f"physical damping b > K·dt/2 = {need:.3g} N·m·s/rad, but the device has "
            f"{limits.physical_damping:g} N·m·s/rad (Colgate and Schenkel); accepted at this "
            f"period: K < {allowed:.4g} N·m/rad in total"
        )
