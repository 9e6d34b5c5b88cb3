"""Property tests of the stick-slip model over random parameters and shaft motions."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.model.params import StickSlipParams
from backend.model.stick_slip import Phase, initial_state, step
from tests.model.strategies import paper_params, params_strategy

# A shaft motion: a sum of two sinusoids plus a drift, sampled at a random period.
motion_strategy = st.tuples(
    st.floats(0.0, 1.0), st.floats(0.1, 5.0),
    st.floats(0.0, 0.5), st.floats(0.1, 20.0),
    st.floats(-1.0, 1.0),
)
period_strategy = st.floats(5e-5, 5e-2)


def shaft(motion: tuple[float, float, float, float, float], t: float) -> tuple[float, ...]:
    a1, f1, a2, f2, drift = motion
    w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
    phi = a1 * math.sin(w1 * t) + a2 * math.sin(w2 * t) + drift * t
    phi_dot = a1 * w1 * math.cos(w1 * t) + a2 * w2 * math.cos(w2 * t) + drift
    phi_ddot = -a1 * w1 * w1 * math.sin(w1 * t) - a2 * w2 * w2 * math.sin(w2 * t)
    return phi, phi_dot, phi_ddot


def run(params: StickSlipParams, motion, dt: float, duration: float, sign: float = 1.0):
    state = initial_state(0.0, sign * shaft(motion, 0.0)[1])
    out = []
    for i in range(1, round(duration / dt) + 1):
        phi, phi_dot, phi_ddot = (sign * x for x in shaft(motion, i * dt))
        state, torque = step(params, state, phi, phi_dot, phi_ddot, dt)
        out.append((state, torque))
    return out


@settings(max_examples=60, deadline=None)
@given(params_strategy, motion_strategy, period_strategy)
def test_torque_is_bounded_and_finite(params, motion, dt) -> None:
    for state, torque in run(params, motion, dt, duration=min(1.0, 400 * dt)):
        assert math.isfinite(torque)
        assert abs(torque) <= params.max_static_torque + 1e-12
        assert math.isfinite(state.theta) and math.isfinite(state.theta_dot)
        if state.phase is Phase.SLIP:
            assert abs(torque) == params.kinetic_torque


@settings(max_examples=40, deadline=None)
@given(params_strategy, motion_strategy, period_strategy)
def test_mirrored_motion_gives_mirrored_torque(params, motion, dt) -> None:
    forward = run(params, motion, dt, duration=min(0.5, 200 * dt))
    backward = run(params, motion, dt, duration=min(0.5, 200 * dt), sign=-1.0)
    for (sf, tf), (sb, tb) in zip(forward, backward, strict=True):
        assert sf.phase == sb.phase
        assert math.isclose(tf, -tb, rel_tol=1e-9, abs_tol=1e-9)


#: Kinetic friction of at least 1 % of T_smax: see :func:`test_model_is_passive`.
dissipating_params = paper_params(min_ratio=0.01)


@settings(max_examples=40, deadline=None)
@given(dissipating_params, motion_strategy)
def test_model_is_passive(params, motion) -> None:
    """The hand never gets back more energy than was stored: ∫T·dφ ≥ −E(0) − ½J·φ̇²max.

    The work is summed at a fine step so the continuous model, not a sampling artefact, is
    judged. E(0) = 0 (relaxed spring). The object's kinetic energy ½J·φ̇² is borrowed at the onset
    of each slip, so it bounds the transient. The trapezoid misjudges each step in which the
    torque jumps (a slip or a stick begins inside it) by up to ½·T_smax·|Δφ|, at random; with
    T_k = 0 nothing is dissipated, and over hundreds of slips that random walk outgrows the
    stored energy (hypothesis found T_k = 0, J = 1e-4: −1.54e-4 J against −1.51e-4 J), so this
    test takes T_k ≥ 1 % of T_smax and the lossless model is checked exactly by
    :func:`test_the_lossless_model_returns_no_more_than_it_stored`.
    """
    dt = 1e-4
    duration = 0.5
    state = initial_state(0.0, shaft(motion, 0.0)[1])
    phi_prev = shaft(motion, 0.0)[0]
    torque_prev = 0.0
    work = 0.0
    v_max = 0.0
    for i in range(1, round(duration / dt) + 1):
        phi, phi_dot, phi_ddot = shaft(motion, i * dt)
        state, torque = step(params, state, phi, phi_dot, phi_ddot, dt)
        work += 0.5 * (torque + torque_prev) * (phi - phi_prev)
        phi_prev, torque_prev = phi, torque
        v_max = max(v_max, abs(phi_dot))
        # Allow the trapezoid's own error: one step's worth of the largest torque change.
        slack = 0.5 * params.inertia * v_max**2 + 2 * params.max_static_torque * v_max * dt
        assert work >= -slack - 1e-12


@pytest.mark.parametrize("t_smax", [0.2, 0.5072172387375948, 1.5])
def test_the_lossless_model_returns_no_more_than_it_stored(t_smax: float) -> None:
    """T_k = 0: nothing dissipates, so the hand's work is W = E(t) − E(0) with the object's
    energy E = ½·k_r·θ² + ½·J·θ̇², and the model is passive if E never exceeds what the hand
    can have stored. E follows the same path at 1 ms and at 0.1 ms steps (the model is exact;
    a time-stepping error would differ) and stays within the spring's energy at T_smax."""
    params = StickSlipParams(1e-4, 88.0, 0.0, t_smax)

    def energies(dt: float) -> list[float]:
        state = initial_state(0.0, 1.0)
        k, j = params.rotary_stiffness, params.inertia
        out = [0.5 * k * state.theta**2 + 0.5 * j * state.theta_dot**2]
        per_ms = round(1e-3 / dt)
        for i in range(1, round(2.0 / dt) + 1):
            state, _ = step(params, state, i * dt, 1.0, 0.0, dt)
            if i % per_ms == 0:
                out.append(0.5 * k * state.theta**2 + 0.5 * j * state.theta_dot**2)
        return out

    coarse, fine = energies(1e-3), energies(1e-4)
    given_back = sum(1 for a, b in itertools.pairwise(coarse) if b < a - 1e-9)
    assert given_back > 50  # the hand really got energy back, again and again
    assert coarse == pytest.approx(fine, abs=1e-9)
    # energy created at the transitions would swing the free object beyond what the spring
    # can hold when it slips (½·T_smax²/k_r, plus ½·J·φ̇² of the object moving with the shaft)
    assert max(coarse) <= 0.5 * t_smax**2 / params.rotary_stiffness + 0.5 * params.inertia + 1e-12


def test_energy_is_dissipated_every_cycle() -> None:
    """At constant velocity each stick-slip cycle takes net work from the hand."""
    params = StickSlipParams(0.01, 100.0, 0.15, 0.65)
    v = 1.0
    dt = 1e-4
    state = initial_state(0.0, v)
    work = 0.0
    cycle_works = []
    previous = state.phase
    for i in range(1, 6000):
        state, torque = step(params, state, v * i * dt, v, 0.0, dt)
        work += torque * v * dt
        if previous is Phase.SLIP and state.phase is Phase.STICK:
            cycle_works.append(work)
            work = 0.0
        previous = state.phase
    assert len(cycle_works) >= 5
    assert all(w > 0 for w in cycle_works[1:])
