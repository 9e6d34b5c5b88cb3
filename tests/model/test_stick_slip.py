"""The stick-slip model against the paper's closed form (eqs. 1–8) and in every situation."""

from __future__ import annotations

import itertools
import math

import pytest

from backend.model.params import StickSlipParams
from backend.model.stick_slip import (
    Phase,
    StickSlipState,
    initial_state,
    presented_torque,
    step,
    step_with_events,
)

BEST = StickSlipParams(inertia=0.0025, rotary_stiffness=100.0, kinetic_torque=0.1,
                       max_static_torque=0.8)
REFERENCE = StickSlipParams(inertia=0.01, rotary_stiffness=100.0, kinetic_torque=0.15,
                            max_static_torque=0.65)


def closed_form(params: StickSlipParams, v: float) -> dict[str, float]:
    """The cycle at constant shaft velocity v > 0, derived in docs/model.md."""
    dt_torque = params.max_static_torque - params.kinetic_torque
    omega = math.sqrt(params.rotary_stiffness / params.inertia)
    alpha = math.atan2(omega * dt_torque / params.rotary_stiffness, v)
    return {
        "stick": 2.0 * dt_torque / (params.rotary_stiffness * v),
        "slip": (2.0 * math.pi - 2.0 * alpha) / omega,
        "restart": 2.0 * params.kinetic_torque - params.max_static_torque,
    }


def run_constant(params: StickSlipParams, v: float, dt: float, duration: float):
    """Drive the shaft at constant v; return (torques, phases, events with absolute times)."""
    state = initial_state(0.0, v)
    torques: list[float] = []
    phases: list[Phase] = []
    events: list[tuple[float, Phase]] = []
    n = round(duration / dt)
    for i in range(n):
        state, torque, new = step_with_events(params, state, v * (i + 1) * dt, v, 0.0, dt)
        events.extend((i * dt + e.offset, e.phase) for e in new)
        torques.append(torque)
        phases.append(state.phase)
    return torques, phases, events


def durations(events: list[tuple[float, Phase]]) -> tuple[list[float], list[float]]:
    sticks: list[float] = []
    slips: list[float] = []
    for (t0, phase), (t1, _) in itertools.pairwise(events):
        (sticks if phase is Phase.STICK else slips).append(t1 - t0)
    return sticks, slips


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
@pytest.mark.parametrize("params", [BEST, REFERENCE], ids=["best", "reference"])
@pytest.mark.parametrize("v", [0.5, 1.0, 2.5])
def test_cycle_matches_closed_form(params: StickSlipParams, v: float, dt: float) -> None:
    expected = closed_form(params, v)
    _, _, events = run_constant(params, v, dt, duration=0.6)
    sticks, slips = durations(events)
    # The first stick starts from a relaxed spring; every later one is a full cycle.
    assert len(sticks) >= 4 and len(slips) >= 4
    for measured in sticks[1:]:
        assert measured == pytest.approx(expected["stick"], rel=0.01)
    for measured in slips:
        assert measured == pytest.approx(expected["slip"], rel=0.01)


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_torque_levels(dt: float) -> None:
    params = REFERENCE
    torques, phases, _ = run_constant(params, 1.0, dt, duration=0.5)
    slip_torques = [t for t, p in zip(torques, phases, strict=True) if p is Phase.SLIP]
    assert slip_torques
    assert all(t == pytest.approx(params.kinetic_torque) for t in slip_torques)
    stick_torques = [t for t, p in zip(torques, phases, strict=True) if p is Phase.STICK]
    assert max(stick_torques) <= params.max_static_torque + 1e-12
    assert max(stick_torques) == pytest.approx(params.max_static_torque, abs=100 * dt)


def test_stick_restarts_at_two_tk_minus_tsmax() -> None:
    params = BEST
    v = 1.0
    state = initial_state(0.0, v)
    restarts = []
    for i in range(2000):
        before = state.phase
        state, _, events = step_with_events(params, state, v * (i + 1) * 1e-4, v, 0.0, 1e-4)
        if before is Phase.SLIP and events and events[-1].phase is Phase.STICK:
            # Torque at the instant of re-sticking: k_r·θ minus the spring's travel since then.
            offset = events[-1].offset
            restarts.append(params.rotary_stiffness * (state.theta - v * (1e-4 - offset)))
    assert len(restarts) >= 3
    for value in restarts:
        assert value == pytest.approx(closed_form(params, v)["restart"], abs=1e-9)


def test_slip_velocity_follows_eq_7() -> None:
    """θ̇(t) during the first slip against eq. 7 with A from eq. 8."""
    params = REFERENCE
    v = 0.8
    dt = 1e-4
    state = initial_state(0.0, v)
    onset = None
    omega = math.sqrt(params.rotary_stiffness / params.inertia)
    amplitude = math.sqrt(
        (params.max_static_torque - params.kinetic_torque) ** 2
        / (params.inertia * params.rotary_stiffness) + v * v
    )
    checked = 0
    for i in range(5000):
        state, _, events = step_with_events(params, state, v * (i + 1) * dt, v, 0.0, dt)
        for event in events:
            if event.phase is Phase.SLIP and onset is None:
                onset = i * dt + event.offset
        if onset is not None and state.phase is Phase.SLIP:
            t = (i + 1) * dt - onset
            eq7 = (
                -(params.max_static_torque - params.kinetic_torque)
                / math.sqrt(params.inertia * params.rotary_stiffness) * math.sin(omega * t)
                + v * math.cos(omega * t)
            )
            eq7_phase_form = amplitude * math.cos(omega * t + math.acos(v / amplitude))
            assert state.theta_dot == pytest.approx(eq7, abs=1e-9)
            assert eq7 == pytest.approx(eq7_phase_form, abs=1e-9)
            checked += 1
        elif onset is not None:
            break
    assert checked > 100


def test_sticking_lengthens_as_tsmax_grows() -> None:
    stick_lengths = []
    for t_smax in (0.5, 0.65, 0.8):
        params = StickSlipParams(0.01, 100.0, 0.1, t_smax)
        _, _, events = run_constant(params, 1.0, 1e-3, 0.8)
        sticks, _ = durations(events)
        stick_lengths.append(sum(sticks[1:]) / len(sticks[1:]))
    assert stick_lengths[0] < stick_lengths[1] < stick_lengths[2]


def test_slipping_shortens_as_stiffness_over_inertia_grows() -> None:
    slip_lengths = []
    for inertia in (0.03, 0.01, 0.0025):  # k_r/J growing
        params = StickSlipParams(inertia, 100.0, 0.15, 0.65)
        _, _, events = run_constant(params, 1.0, 1e-3, 1.5)
        _, slips = durations(events)
        slip_lengths.append(sum(slips) / len(slips))
    assert slip_lengths[0] > slip_lengths[1] > slip_lengths[2]


@pytest.mark.parametrize("v", [0.7, -0.7])
def test_both_directions_are_mirror_images(v: float) -> None:
    forward, phases_f, events_f = run_constant(BEST, abs(v), 1e-3, 0.5)
    backward, phases_b, events_b = run_constant(BEST, -abs(v), 1e-3, 0.5)
    assert phases_f == phases_b
    assert [-t for t in backward] == pytest.approx(forward, abs=1e-12)
    assert [t for t, _ in events_b] == pytest.approx([t for t, _ in events_f], abs=1e-12)


def test_reversing_while_stuck_unloads_through_zero_without_slip() -> None:
    params = REFERENCE
    dt = 1e-3
    state = initial_state(0.0, 0.0)
    phi = 0.0
    torques = []
    # Load the spring to half of T_smax, then reverse and unload it to the other side's half.
    path = [0.00025 * (i + 1) for i in range(13)]
    path += [0.00325 - 0.00025 * (i + 1) for i in range(26)]
    for target in path:
        velocity = (target - phi) / dt
        phi = target
        state, torque = step(params, state, phi, velocity, 0.0, dt)
        torques.append(torque)
        assert state.phase is Phase.STICK
    assert max(torques) == pytest.approx(params.max_static_torque / 2)
    assert min(torques) == pytest.approx(-params.max_static_torque / 2)
    assert any(abs(t) < 1e-9 for t in torques)  # passed through zero


def test_knee_at_rest_stays_stuck_and_silent() -> None:
    state = initial_state(0.3, 0.0)
    for _ in range(1000):
        state, torque = step(BEST, state, 0.3, 0.0, 0.0, 1e-3)
        assert torque == 0.0
        assert state.phase is Phase.STICK


def test_rest_after_slip_settles_with_no_chattering() -> None:
    """Stop the knee mid-slip: the object catches the resting shaft once and stays stuck."""
    params = REFERENCE
    state = initial_state(0.0, 1.0)
    dt = 1e-3
    i = 0
    while state.phase is Phase.STICK:
        i += 1
        state, _ = step(params, state, i * dt, 1.0, 0.0, dt)
    phi = i * dt
    transitions = 0
    previous = state.phase
    for _ in range(2000):
        state, torque = step(params, state, phi, 0.0, 0.0, dt)
        if state.phase is not previous:
            transitions += 1
            previous = state.phase
        assert abs(torque) <= params.max_static_torque
    assert state.phase is Phase.STICK
    assert transitions == 1


def test_slow_creep_does_not_chatter() -> None:
    """At a tiny velocity the phase changes only as often as the closed-form cycle allows."""
    params = BEST
    v = 1e-3
    _, _phases, events = run_constant(params, v, 1e-3, 30.0)
    cycle = closed_form(params, v)
    full_cycles = 30.0 / (cycle["stick"] + cycle["slip"])
    assert len(events) <= 2 * math.ceil(full_cycles) + 2


@pytest.mark.parametrize("dt", [5e-5, 1e-4, 1e-3, 5e-3, 2e-2, 5e-2])
def test_every_period_stays_bounded(dt: float) -> None:
    torques, _, _ = run_constant(BEST, 2.0, dt, duration=2.0)
    assert all(math.isfinite(t) and abs(t) <= BEST.max_static_torque for t in torques)


def test_one_late_period_changes_nothing_at_constant_velocity() -> None:
    """A single 37 ms overrun in a 1 kHz stream still lands on the closed-form cycle."""
    params = REFERENCE
    v = 1.0
    periods = [1e-3] * 200 + [0.037] + [1e-3] * 400
    state = initial_state(0.0, v)
    t = 0.0
    events: list[tuple[float, Phase]] = []
    for dt in periods:
        state, torque, new = step_with_events(params, state, v * (t + dt), v, 0.0, dt)
        events.extend((t + e.offset, e.phase) for e in new)
        t += dt
        assert abs(torque) <= params.max_static_torque
    sticks, slips = durations(events)
    expected = closed_form(params, v)
    assert all(s == pytest.approx(expected["stick"], rel=1e-6) for s in sticks[1:])
    assert all(s == pytest.approx(expected["slip"], rel=1e-6) for s in slips)


def test_inertial_term_of_eq_3_breaks_the_stick_earlier() -> None:
    """J·θ̈ adds to k_r·θ: accelerating the knee makes the stick break at a smaller θ."""
    params = StickSlipParams(0.03, 100.0, 0.1, 0.8)
    theta_at_break = []
    for accel in (0.0, 10.0):
        state = initial_state(0.0, 0.5)
        i = 0
        while state.phase is Phase.STICK:
            i += 1
            state, _, events = step_with_events(params, state, 0.5 * i * 1e-3, 0.5, accel, 1e-3)
        theta_at_break.append(0.5 * ((i - 1) * 1e-3 + events[0].offset))
    assert theta_at_break[0] == pytest.approx(0.8 / 100.0)
    assert theta_at_break[1] == pytest.approx((0.8 - 0.03 * 10.0) / 100.0)


def test_presented_torque_reads_the_phase() -> None:
    stuck = StickSlipState(0.004, 0.0, Phase.STICK, 0, 0.0, 0.0)
    slipping = StickSlipState(0.004, 0.0, Phase.SLIP, -1, 0.0, 0.0)
    assert presented_torque(BEST, stuck) == pytest.approx(0.4)
    assert presented_torque(BEST, slipping) == pytest.approx(-0.1)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_bad_period_is_refused(dt: float) -> None:
    with pytest.raises(ValueError, match="dt must be a finite period > 0 s"):
        step(BEST, initial_state(), 0.0, 0.0, 0.0, dt)
