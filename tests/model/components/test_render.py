"""Render models: loading, storage form, validation, and properties of composed models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.model import render
from backend.model.components import DeviceLimits
from backend.model.components.contracture import ContractureParams
from backend.model.components.crepitus import CrepitusParams
from backend.model.components.rigidity import RigidityParams
from backend.model.components.roughness import RoughnessParams
from backend.model.components.slip_transient import SlipTransientParams
from backend.model.components.spasticity import SpasticityParams
from backend.model.params import StickSlipParams
from backend.model.render import Component, RenderModel, RenderModelError
from tests.model.components.helpers import Motion, run

TWO = """
[[component]]
kind = "crepitus"
window = [0.5, 1.3]
direction = "flexion"

[[component]]
kind = "rigidity"
torque = 0.6
"""


def test_toml_model_sums_its_components_and_names_them() -> None:
    model = render.from_toml(TWO)
    assert model.names == ("crepitus", "rigidity")
    assert model.columns == ("torque_crepitus", "torque_rigidity")
    state = render.initial_state(model, 0.6, 0.0)
    for i in range(1, 200):
        state, total = render.step(model, state, 0.6 + 1e-3 * i, 1.0, 0.0, 1e-3)
        assert total == pytest.approx(sum(state.torques), abs=1e-15)
    assert state.torques[1] == pytest.approx(0.6)


def test_repeated_kinds_get_unique_names() -> None:
    text = '[[component]]\nkind = "rigidity"\n' * 2 + '[[component]]\nkind = "rigidity"\n' \
        'name = "rigidity_2"\n'
    model = render.from_toml(text)
    assert model.names == ("rigidity", "rigidity_3", "rigidity_2")
    assert len(set(model.columns)) == 3


def test_as_dict_round_trips() -> None:
    model = render.from_toml(TWO + '[[component]]\nkind = "slip_transient"\ntrigger = "crepitus"\n')
    stored = model.as_dict()
    assert stored["component"][2]["trigger"]["kind"] == "crepitus"
    assert stored["component"][2]["trigger"]["window"] == [0.5, 1.3]
    assert render.from_dict(stored) == model


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"needs at least one \[\[component\]\] table with a kind \(crepitus, roughness"),
        ('[[component]]\nkind = "magic"\n', r"component 1: kind must be one of crepitus, "),
        ('[[component]]\nkind = "rigidity"\ntorq = 1\n',
         r"component 1 \(rigidity\): rigidity: unknown parameter torq \(accepted: torque,"),
        ('[[component]]\nkind = "rigidity"\ncogwheel = 3\n', r"cogwheel must be one of"),
        ('[[component]]\nkind = "slip_transient"\ntrigger = "crepitus"\n',
         r"trigger 'crepitus' is not an earlier crepitus or roughness component"),
        ('[[component]]\nkind = "rigidity"\nname = "a"\n[[component]]\nkind = "rigidity"\n'
         'name = "a"\n', r"component names must be unique, repeated: a"),
        ('[[component]]\nkind = "rigidity"\nname = "A b"\n', r"component name must be lower-case"),
        ("title = 1\n[[component]]\nkind = 'rigidity'\n", r"unknown key title \(accepted: comp"),
        ("[[component]\n", r"not valid TOML"),
    ],
)
def test_loader_errors_say_where_and_what_is_accepted(text: str, message: str) -> None:
    with pytest.raises(RenderModelError, match=message):
        render.from_toml(text)


def test_stiffness_beyond_the_sampled_spring_bound_is_refused_at_1khz_not_10khz() -> None:
    stiff = render.from_toml('[[component]]\nkind = "rigidity"\npresliding_stiffness = 900\n')
    with pytest.raises(RenderModelError,
                       match=r"'rigidity' \(rigidity\): presliding_stiffness is too stiff for dt = "
                       r"0.001 s: .* b > K·dt/2 = 0.45 N·m·s/rad"):
        render.validate(stiff, 1e-3)
    render.validate(stiff, 1e-4)
    with pytest.raises(RenderModelError, match=r"k_r is too stiff"):
        render.validate(render.from_stick_slip(StickSlipParams(0.01, 700.0, 0.1, 0.8)), 1e-3)
    with pytest.raises(RenderModelError, match=r"dt must be > 0 s"):
        render.validate(stiff, 0.0)


def test_torque_beyond_the_device_is_refused() -> None:
    strong = render.from_toml('[[component]]\nkind = "rigidity"\ntorque = 2.7\n')
    with pytest.raises(RenderModelError, match=r"peak torque 2.7 N·m exceeds what the device can"):
        render.validate(strong, 1e-3)
    pair = render.from_toml('[[component]]\nkind = "rigidity"\ntorque = 1.5\n' * 2)
    with pytest.raises(RenderModelError, match=r"peak torques sum to 3 N·m \(rigidity 1.5, rigid"):
        render.validate(pair, 1e-3)
    render.validate(pair, 1e-3, DeviceLimits(torque_limit=4.0))


# --- Composed models: hypothesis -------------------------------------------------------------

stick_slips = st.builds(
    lambda inertia, k_r, t_smax, ratio: StickSlipParams(inertia, k_r, ratio * t_smax, t_smax),
    st.floats(1e-3, 0.01), st.floats(20.0, 200.0), st.floats(0.1, 0.5), st.floats(0.05, 0.6),
)
windows = st.one_of(
    st.none(), st.tuples(st.floats(-0.2, 0.8), st.floats(0.4, 1.2)).map(
        lambda w: (w[0], w[0] + w[1])
    )
)
crepitus = st.builds(
    lambda model, window, direction: CrepitusParams(model=model, window=window, taper=0.1,
                                                    direction=direction),
    stick_slips, windows, st.sampled_from(["both", "flexion", "extension"]),
)
BUILDERS = {
    "crepitus": crepitus,
    "roughness": st.builds(
        lambda m, g, d, s: RoughnessParams(model=m, grains_per_radian=g, depth=d, seed=s,
                                           modulate_kinetic=True),
        stick_slips, st.floats(1.0, 20.0), st.floats(0.0, 0.6), st.integers(0, 99),
    ),
    "slip_transient": st.builds(
        lambda trigger, a, tau, f: SlipTransientParams(trigger, a, tau, f, 0.1),
        crepitus, st.floats(0.0, 0.3), st.floats(0.003, 0.03), st.floats(60.0, 120.0),
    ),
    "spasticity": st.builds(
        lambda k, b, lam, mu, kr, sat: SpasticityParams(
            passive_stiffness=k, passive_damping=b, threshold=lam, velocity_sensitivity=mu,
            reflex_stiffness=kr, reflex_saturation=sat, max_torque=0.5),
        st.floats(0.0, 0.3), st.floats(0.0, 0.05), st.floats(0.2, 1.6), st.floats(0.0, 0.3),
        st.floats(0.0, 2.0), st.floats(0.05, 0.2),
    ),
    "rigidity": st.builds(
        lambda t, k, cog, m: RigidityParams(t, k, cog, m),
        st.floats(0.05, 0.5), st.floats(5.0, 100.0),
        st.sampled_from(["none", "tremor", "detents"]), st.floats(0.0, 0.9),
    ),
    "contracture": st.builds(
        lambda lim, side, feel: ContractureParams(lim, side, feel, max_torque=0.5),
        st.floats(0.3, 1.6), st.sampled_from(["flexion", "extension"]),
        st.sampled_from(["soft", "firm", "hard"]),
    ),
}
# Each kind equally likely (st.one_of would favour its first branch).
components = st.sampled_from(sorted(BUILDERS)).flatmap(
    lambda kind: BUILDERS[kind].map(lambda p: (kind, p))
)


def compose(parts: list[tuple[str, object]]) -> RenderModel:
    return RenderModel(tuple(Component(f"{kind}_{i}", kind, p) for i, (kind, p) in
                             enumerate(parts)))


def periodic(a1: float, a2: float, f: float, center: float, sign: float = 1.0) -> Motion:
    """A flexion–extension cycle of period 1/f [s]: fundamental plus second harmonic."""
    w = 2 * math.pi * f

    def motion(t: float) -> tuple[float, float, float]:
        phi = a1 * math.sin(w * t) + a2 * math.sin(2 * w * t + 0.3) - a2 * math.sin(0.3)
        v = a1 * w * math.cos(w * t) + 2 * a2 * w * math.cos(2 * w * t + 0.3)
        acc = -a1 * w * w * math.sin(w * t) - 4 * a2 * w * w * math.sin(2 * w * t + 0.3)
        return center + sign * phi, sign * v, sign * acc

    return motion


motions = st.tuples(st.floats(0.1, 0.7), st.floats(0.0, 0.2), st.floats(0.5, 1.5),
                    st.floats(0.4, 1.2))
periods = st.sampled_from([1e-3, 1e-4])
SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(st.lists(components, min_size=1, max_size=4), motions, periods)
def test_composed_models_are_bounded_finite_and_passive_over_cycles(parts, motion, dt) -> None:
    model = compose(parts)
    a1, a2, f, center = motion
    # A whole number of steps per cycle, so that the cycle ends where it began: otherwise a
    # constant torque times the leftover angle reads as work done on the leg.
    f = 1.0 / (round(1.0 / (f * dt)) * dt)
    cycles = 2
    result = run(model, periodic(a1, a2, f, center), dt, cycles / f)
    assert np.all(np.isfinite(result.torque)) and np.all(np.isfinite(result.parts))
    assert np.max(np.abs(result.torque)) <= model.peak_torque() + 1e-9
    # Passivity: at the end of each complete cycle the wearer has lost energy, up to what the
    # stick-slip objects borrow (½·J·φ̇², their kinetic energy, which the model never presents)
    # and the trapezoid's own error.
    v_max = float(np.max(np.abs(result.phi_dot)))
    borrowed = sum(
        0.5 * p.model.inertia * v_max**2 if kind in ("crepitus", "roughness") else 0.0
        for kind, p in parts
    )
    trapezoid = 0.5 * float(np.sum(np.abs(np.diff(result.torque)) * np.abs(np.diff(result.phi))))
    work = result.work()
    for k in range(1, cycles + 1):
        assert work[round(k / (f * dt))] >= -borrowed - trapezoid - 1e-12


symmetric = st.one_of(
    st.builds(lambda m: ("crepitus", CrepitusParams(model=m)), stick_slips),
    st.builds(lambda m, half: ("crepitus", CrepitusParams(model=m, window=(-half, half))),
              stick_slips, st.floats(0.3, 1.0)),
    st.builds(lambda t, k, cog, m: ("rigidity", RigidityParams(t, k, cog, m)),
              st.floats(0.05, 0.5), st.floats(5.0, 100.0),
              st.sampled_from(["none", "tremor", "detents"]), st.floats(0.0, 0.9)),
    st.builds(lambda m, a: ("slip_transient", SlipTransientParams(CrepitusParams(model=m), a)),
              stick_slips, st.floats(0.0, 0.3)),
)


@SETTINGS
@given(st.lists(symmetric, min_size=1, max_size=3), motions, periods)
def test_symmetric_models_mirror_the_motion(parts, motion, dt) -> None:
    model = compose(parts)
    a1, a2, f, _ = motion
    forward = run(model, periodic(a1, a2, f, 0.0), dt, 1.0 / f)
    backward = run(model, periodic(a1, a2, f, 0.0, sign=-1.0), dt, 1.0 / f)
    assert np.allclose(forward.torque, -backward.torque, rtol=1e-9, atol=1e-9)
