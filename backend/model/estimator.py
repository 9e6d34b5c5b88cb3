"""Velocity and acceleration of the knee from encoder angles, by filtered differentiation.

Pure: the period dt [s] is passed in with each sample. Each estimator instance keeps its own
filter state and is not thread-safe; it belongs to one loop.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class MotionEstimate(NamedTuple):
    """Estimated shaft motion: φ̇ [rad/s] and φ̈ [rad/s²]."""

    velocity: float
    acceleration: float


class MotionEstimator:
    """Backward differences smoothed by first-order low-pass filters.

    Args:
        velocity_cutoff_hz: cut-off of the velocity filter [Hz], > 0.
        acceleration_cutoff_hz: cut-off of the acceleration filter [Hz], > 0 (eq. 3's J·θ̈
            term uses it; a lower cut-off keeps encoder noise out of the stick/slip decision).
    """

    def __init__(self, velocity_cutoff_hz: float = 50.0, acceleration_cutoff_hz: float = 20.0):
        for name, value in (
            ("velocity_cutoff_hz", velocity_cutoff_hz),
            ("acceleration_cutoff_hz", acceleration_cutoff_hz),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite frequency > 0 Hz, got {value!r}")
        self._w_v = 2.0 * math.pi * velocity_cutoff_hz
        self._w_a = 2.0 * math.pi * acceleration_cutoff_hz
        self._angle: float | None = None
        self._velocity = 0.0
        self._acceleration = 0.0

    def reset(self, angle: float | None = None) -> None:
        """Forget the history; the next sample (or ``angle`` [rad] now) starts at rest."""
        self._angle = angle
        self._velocity = 0.0
        self._acceleration = 0.0

    def update(self, angle: float, dt: float) -> MotionEstimate:
        """Feed the angle [rad] measured ``dt`` [s] after the previous one."""
        previous = self._angle
        self._angle = angle
        if previous is None or not dt > 0.0:
            return MotionEstimate(self._velocity, self._acceleration)
        raw_velocity = (angle - previous) / dt
        old_velocity = self._velocity
        velocity = old_velocity + (raw_velocity - old_velocity) * (1.0 - math.exp(-self._w_v * dt))
        raw_acceleration = (velocity - old_velocity) / dt
        acceleration = self._acceleration + (raw_acceleration - self._acceleration) * (
            1.0 - math.exp(-self._w_a * dt)
        )
        self._velocity = velocity
        self._acceleration = acceleration
        return MotionEstimate(velocity, acceleration)
