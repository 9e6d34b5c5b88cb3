"""Filtered differentiation of encoder angles."""

from __future__ import annotations

import math

import pytest

from backend.model.estimator import MotionEstimator


def test_constant_velocity_is_recovered() -> None:
    est = MotionEstimator(velocity_cutoff_hz=50.0)
    est.reset(0.0)
    estimate = None
    for i in range(1, 500):
        estimate = est.update(1.5 * i * 1e-3, 1e-3)
    assert estimate is not None
    assert estimate.velocity == pytest.approx(1.5, rel=1e-6)
    assert estimate.acceleration == pytest.approx(0.0, abs=1e-3)


def test_constant_acceleration_is_recovered_after_the_filter_lag() -> None:
    est = MotionEstimator(velocity_cutoff_hz=100.0, acceleration_cutoff_hz=50.0)
    est.reset(0.0)
    dt = 1e-3
    estimate = None
    for i in range(1, 1000):
        t = i * dt
        estimate = est.update(0.5 * 4.0 * t * t, dt)
    assert estimate is not None
    assert estimate.acceleration == pytest.approx(4.0, rel=0.01)
    # The velocity lags by about one filter time constant.
    assert estimate.velocity == pytest.approx(4.0 * (0.999 - 1 / (2 * math.pi * 100)), rel=0.01)


def test_quantization_noise_is_smoothed() -> None:
    counts_per_radian = 2000 * 86 / (2 * math.pi)
    est = MotionEstimator(velocity_cutoff_hz=30.0)
    est.reset(0.0)
    dt = 1e-3
    velocities = []
    for i in range(1, 2000):
        angle = round(0.01 * i * dt * counts_per_radian) / counts_per_radian
        velocities.append(est.update(angle, dt).velocity)
    settled = velocities[500:]
    raw_step = 1 / counts_per_radian / dt  # one count per period
    assert max(settled) - min(settled) < 0.5 * raw_step
    assert sum(settled) / len(settled) == pytest.approx(0.01, rel=0.02)


def test_first_sample_reads_as_rest_and_bad_cutoff_is_refused() -> None:
    est = MotionEstimator()
    assert est.update(1.0, 1e-3) == (0.0, 0.0)
    with pytest.raises(ValueError, match="velocity_cutoff_hz"):
        MotionEstimator(velocity_cutoff_hz=0.0)


def test_the_gains_kept_for_a_repeated_period_give_the_values_computed_anew() -> None:
    """The first-order filters written with their gains 1 − e^(−ω·dt) computed every sample,
    against the estimator, which keeps them while dt repeats: equal to the bit, through
    changes of dt, a gap (dt = 0) and a reset."""
    w_v, w_a = 2.0 * math.pi * 50.0, 2.0 * math.pi * 20.0
    periods = [1e-3] * 5 + [2e-3, 1e-3, 0.0, 1e-3, 7e-4, 7e-4, 1e-3] * 3
    estimator, named = MotionEstimator(50.0, 20.0), MotionEstimator(50.0, 20.0)
    previous: float | None = None
    velocity = acceleration = 0.0
    for i, dt in enumerate(periods):
        if i == 20:
            estimator.reset()
            named.reset()
            previous, velocity, acceleration = None, 0.0, 0.0
        angle = 0.4 * math.sin(0.37 * i) + 0.01 * i
        got = estimator.rates(angle, dt)
        estimate = named.update(angle, dt)  # the same, as a MotionEstimate
        assert (estimate.velocity, estimate.acceleration) == got
        if previous is not None and dt > 0.0:
            new_velocity = velocity + ((angle - previous) / dt - velocity) * (
                1.0 - math.exp(-w_v * dt)
            )
            acceleration = acceleration + ((new_velocity - velocity) / dt - acceleration) * (
                1.0 - math.exp(-w_a * dt)
            )
            velocity = new_velocity
        previous = angle
        assert (got[0].hex(), got[1].hex()) == (velocity.hex(), acceleration.hex()), i
