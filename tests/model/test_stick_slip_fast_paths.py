"""The stick-slip step's written-out fast paths agree, to the bit, with the general ones.

:func:`step` handles a step that stays stuck, and the torque, itself; ``_advance`` decides the
common slip step (it goes on through the period) without calling ``_slip_end``. Each copy is
checked here against the path it short-cuts, over random states, motions and periods.
"""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from backend.model.params import StickSlipParams
from backend.model.stick_slip import (
    Phase,
    StickSlipState,
    _slip_end,
    presented_torque,
    step,
    step_with_events,
)
from tests.model.strategies import params_strategy

state_strategy = st.builds(
    lambda theta, theta_dot, phase, direction, phi, phi_dot: StickSlipState(
        theta, theta_dot, phase, direction if phase is Phase.SLIP else 0, phi, phi_dot
    ),
    st.floats(-0.05, 0.05),
    st.floats(-5.0, 5.0),
    st.sampled_from([Phase.STICK, Phase.SLIP]),
    st.sampled_from([-1, 1]),
    st.floats(-1.0, 1.0),
    st.floats(-5.0, 5.0),
)
inputs_strategy = st.tuples(
    st.floats(-0.02, 0.02), st.floats(-5.0, 5.0), st.floats(-200.0, 200.0)
)
period_strategy = st.sampled_from([1e-3, 1e-4, 2.5e-4]) | st.floats(1e-5, 2e-2)


def bits(values: tuple[object, ...]) -> tuple[object, ...]:
    return tuple(v.hex() if isinstance(v, float) else v for v in values)


@settings(max_examples=400, deadline=None)
@given(params_strategy, state_strategy, inputs_strategy, period_strategy)
def test_step_equals_the_general_step_to_the_bit(
    params: StickSlipParams,
    state: StickSlipState,
    inputs: tuple[float, float, float],
    dt: float,
) -> None:
    """``step_with_events`` runs the general path (``_advance``, then ``presented_torque``)."""
    delta, phi_dot, phi_ddot = inputs
    phi = state.phi + delta
    fast, torque = step(params, state, phi, phi_dot, phi_ddot, dt)
    general, general_torque, _ = step_with_events(params, state, phi, phi_dot, phi_ddot, dt)
    assert type(fast) is StickSlipState and isinstance(fast.phase, Phase)
    assert bits(fast) == bits(general)
    assert torque.hex() == general_torque.hex() == presented_torque(params, fast).hex()


@settings(max_examples=400, deadline=None)
@given(params_strategy, st.floats(-0.05, 0.05), st.floats(-5.0, 5.0), st.sampled_from([-1, 1]),
       inputs_strategy, period_strategy)  # fmt: skip
def test_a_slip_step_ends_where_the_slip_end_search_says(
    params: StickSlipParams,
    theta: float,
    theta_dot: float,
    direction: int,
    inputs: tuple[float, float, float],
    dt: float,
) -> None:
    """A step starting in slip: it stays in slip, at the oscillator's closed form, exactly
    when ``_slip_end`` finds no end inside the period; else the slip ends (stick or slip)."""
    delta, phi_dot, phi_ddot = inputs
    phi0, v0 = 0.3, phi_dot - phi_ddot * dt
    state = StickSlipState(theta, theta_dot, Phase.SLIP, direction, phi0, v0)
    k_r, inertia = params.rotary_stiffness, params.inertia
    omega = math.sqrt(k_r / inertia)
    offset = direction * params.kinetic_torque / k_r
    x0 = theta - offset
    end = _slip_end(omega, x0, theta_dot, v0, phi_ddot, direction, dt, False)
    new, torque, events = step_with_events(params, state, phi0 + delta, phi_dot, phi_ddot, dt)
    if end is None:
        c, s = math.cos(omega * dt), math.sin(omega * dt)
        expected = offset + x0 * c + (theta_dot / omega) * s
        assert events == [] and new.phase is Phase.SLIP and new.slip_direction == direction
        assert new.theta.hex() == expected.hex()
        assert new.theta_dot.hex() == (-x0 * omega * s + theta_dot * c).hex()
        assert torque == direction * params.kinetic_torque
    else:
        assert events and events[0].phase is Phase.STICK and events[0].offset == end
