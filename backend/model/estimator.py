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
        #: The period [s] the gains below are for (NaN: none yet).
        self._dt = math.nan
        self._gain_v = 0.0
        self._gain_a = 0.0

    def reset(self, angle: float | None = None) -> None:
        """Forget the history; the next sample (or ``angle`` [rad] now) starts at rest."""
        self._angle = angle
        self._velocity = 0.0
        self._acceleration = 0.0

    def update(self, angle: float, dt: float) -> MotionEstimate:
        """Feed the angle [rad] measured ``dt`` [s] after the previous one."""
        return MotionEstimate(*self.rates(angle, dt))

    def rates(self, angle: float, dt: float) -> tuple[float, float]:
        """:meth:`update` as a plain tuple (φ̇ [rad/s], φ̈ [rad/s²]): the control loop's call.

        The filters' gains 1 − e^(−ω·dt) are kept for the last ``dt`` (the loop's period
        repeats), the same values as computed anew."""
        previous = self._angle
        self._angle = angle
        if previous is None or not dt > 0.0:
            return self._velocity, self._acceleration
        if dt != self._dt:
            self._dt = dt
            self._gain_v = 1.0 - math.exp(-self._w_v * dt)
            self._gain_a = 1.0 - math.exp(-self._w_a * dt)
        old_velocity = self._velocity
        velocity = old_velocity + ((angle - previous) / dt - old_velocity) * self._gain_v
        old_acceleration = self._acceleration
        acceleration = (
            old_acceleration + ((velocity - old_velocity) / dt - old_acceleration) * self._gain_a
        )
        self._velocity = velocity
        self._acceleration = acceleration
        return velocity, acceleration
