"""Fixed-rate scheduling on absolute deadlines (no drift), with lateness measurement.

Deadline k is ``t0 + k·period`` on a :class:`~backend.clock.Clock` (the monotonic clock when
serving, a virtual clock in tests); each wait sleeps until the next deadline. A deadline missed
by more than a whole period is an overrun: the schedule skips ahead rather than bursting to
catch up.
"""

from __future__ import annotations

from typing import NamedTuple

from backend.clock import REAL_CLOCK, Clock


class Tick(NamedTuple):
    """One wake-up: ``now`` [s, monotonic], ``lateness`` after its deadline [s], ``skipped``
    deadlines dropped since the previous tick (overruns)."""

    now: float
    lateness: float
    skipped: int


class DeadlineScheduler:
    """Wakes at ``t0 + k·period``. Not thread-safe: one loop owns it.

    Args:
        period_s: the period [s], > 0.
        spin_s: busy-wait this long before each deadline instead of sleeping [s]; 0 = pure
            sleep (spinning holds a CPU and, in Python, competes for the GIL).
        clock: the time source; the real monotonic clock by default.
    """

    def __init__(self, period_s: float, spin_s: float = 0.0, clock: Clock = REAL_CLOCK) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0 s, got {period_s!r}")
        self.clock = clock
        self.period_ns = round(period_s * 1e9)
        self.spin_ns = round(spin_s * 1e9)
        self._next_ns = 0

    def start(self) -> None:
        """Set deadline 0 to now."""
        self._next_ns = self.clock.monotonic_ns() + self.period_ns

    def shift(self, seconds: float) -> None:
        """Move the next deadline (and so the whole grid) by ``seconds`` (phase adjustment)."""
        self._next_ns += round(seconds * 1e9)

    def wait(self) -> Tick:
        """Sleep until the next deadline and return how late the wake-up was."""
        return Tick(*self.next())

    def next(self) -> tuple[float, float, int]:
        """:meth:`wait` as a plain tuple (now [s], lateness [s], skipped): the loop's call."""
        clock = self.clock
        deadline = self._next_ns
        if not self.spin_ns:
            clock.sleep_until(deadline)  # at once if the deadline has passed
        else:
            self._spin_until(deadline)
        now = clock.monotonic_ns()
        late = now - deadline
        period_ns = self.period_ns
        if late < period_ns:
            self._next_ns = deadline + period_ns
            return now / 1e9, late / 1e9, 0
        skipped = int(late // period_ns)
        self._next_ns = deadline + (skipped + 1) * period_ns
        return now / 1e9, late / 1e9, skipped

    def _spin_until(self, deadline: int) -> None:
        """Sleep to ``spin_s`` before ``deadline`` [ns], then busy-wait to it."""
        clock = self.clock
        if deadline - self.spin_ns > clock.monotonic_ns():
            clock.sleep_until(deadline - self.spin_ns)
        while clock.monotonic_ns() < deadline:
            pass


class SamplePhaseLock:
    """Keeps the loop's ticks a fixed time after the device's sample arrivals.

    A streaming device sends samples on its own clock. A free-running host loop at the same
    nominal rate sees each sample after a random delay of 0…1 period (on average half a period
    of sample-to-command latency), and the two clocks slowly beat against each other, so now and
    then a tick sees no new sample and the next one two. This phase lock nudges the schedule a
    little every tick so the tick comes ``target_s`` after a sample arrives. It is a first-order
    phase-locked loop: the rate follows the device clock and the absolute deadlines still keep
    the grid from drifting.

    Args:
        period_s: the loop period [s].
        target_s: the wanted delay from a sample's arrival to the tick that uses it [s].
        gain: fraction of the phase error corrected per tick (0 < gain ≤ 1).
    """

    def __init__(self, period_s: float, target_s: float = 0.0003, gain: float = 0.05) -> None:
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {gain!r}")
        if not 0.0 <= target_s < period_s:
            raise ValueError(f"target_s must be in [0, period_s), got {target_s!r}")
        self.period_s = period_s
        self.target_s = target_s
        self.gain = gain

    def error(self, age_s: float) -> float:
        """Phase error [s] for a sample that arrived ``age_s`` before the tick, wrapped into
        (−period/2, period/2]: positive means the tick comes too late after its sample."""
        half = self.period_s / 2.0
        return ((age_s - self.target_s + half) % self.period_s) - half

    def correction(self, age_s: float) -> float:
        """How far to shift the schedule [s] (negative: earlier). Stale samples give 0."""
        if not 0.0 <= age_s < self.period_s:
            return 0.0
        return -self.gain * self.error(age_s)
