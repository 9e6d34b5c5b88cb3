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
