"""rigidity: lead pipe (velocity-independent, symmetric, no chatter) and cogwheel ratchets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.model.components import ComponentError
from backend.model.components.rigidity import RigidityParams
from tests.model.components.helpers import constant, one, run, sine, spectrum_peak

LEAD_PIPE = RigidityParams(torque=0.8, presliding_stiffness=40.0)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_lead_pipe_is_nearly_velocity_independent_and_equal_both_ways(
    dt: float, direction: float
) -> None:
    levels = []
    for speed in (0.1, 0.5, 1.5, 4.0):
        result = run(one("rigidity", "rigidity", LEAD_PIPE), constant(direction * speed), dt,
                     0.3 / speed)
        levels.append(result.torque[-1])
    assert np.allclose(levels, direction * 0.8, rtol=0.01)


def test_reversal_passes_through_zero_without_chatter(dt: float) -> None:
    result = run(one("rigidity", "rigidity", LEAD_PIPE), sine(0.5, 0.5, 0.6), dt, 4.0)
    steps = np.abs(np.diff(result.torque))
    assert np.all(steps <= 40.0 * np.abs(np.diff(result.phi)) + 1e-12)
    # The sign changes once per reversal (4 in 4 s at 0.5 Hz), not back and forth.
    signs = np.sign(result.torque[np.abs(result.torque) > 0.05])
    assert np.count_nonzero(np.diff(signs)) == 4


def test_cogwheel_tremor_shows_the_ratchet_frequency(dt: float) -> None:
    params = RigidityParams(cogwheel="tremor", tremor_frequency=6.0, modulation=0.6)
    result = run(one("rigidity", "rigidity", params), constant(0.5), dt, 4.0)
    assert spectrum_peak(result.torque[round(0.1 / dt):], dt, low=1.0) == pytest.approx(
        6.0, abs=0.1
    )
    assert result.torque.min() < 0.5 * 0.8 < 0.8 - 1e-3 < result.torque.max() + 2e-3


def test_cogwheel_detents_ratchet_at_velocity_over_pitch(dt: float) -> None:
    params = RigidityParams(cogwheel="detents", detent_pitch=0.1, modulation=0.5)
    result = run(one("rigidity", "rigidity", params), constant(0.5), dt, 4.0)
    assert spectrum_peak(result.torque[round(0.1 / dt):], dt, low=1.0) == pytest.approx(
        0.5 / 0.1, abs=0.1
    )


@settings(max_examples=30, deadline=None)
@given(
    st.floats(0.05, 2.0), st.floats(5.0, 200.0), st.sampled_from(["none", "tremor", "detents"]),
    st.floats(0.0, 0.95), st.floats(0.05, 1.0), st.floats(0.1, 3.0), st.floats(0.05, 0.5),
    st.sampled_from([1e-3, 1e-4]),
)
def test_any_rigidity_never_returns_more_than_it_took(
    torque: float, stiffness: float, cogwheel: str, depth: float, amplitude: float,
    frequency: float, pitch: float, dt: float,
) -> None:
    params = RigidityParams(torque=torque, presliding_stiffness=stiffness, cogwheel=cogwheel,
                            modulation=depth, detent_pitch=pitch)
    result = run(one("r", "rigidity", params), sine(amplitude, frequency, 0.5), dt,
                 min(2.0, 1500 * dt))
    # Work so far ≥ −(stored elastic energy now) ≥ −T²/(2K), up to the trapezoid's error.
    stored = result.torque**2 / (2 * stiffness)
    slack = torque * np.abs(np.diff(result.phi, prepend=result.phi[0]))
    assert np.all(result.work() + stored >= -slack - 1e-12)


def test_bad_values_are_refused() -> None:
    with pytest.raises(ComponentError, match=r"tremor_frequency \[Hz\] must be in \[4, 8\]"):
        RigidityParams(cogwheel="tremor", tremor_frequency=12.0)
    with pytest.raises(ComponentError, match=r"cogwheel must be one of 'none', 'tremor'"):
        RigidityParams(cogwheel="gear")
