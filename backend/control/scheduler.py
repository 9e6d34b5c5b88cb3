"""Fixed-rate scheduling on absolute deadlines (no drift), with lateness measurement.

Deadline k is ``t0 + k·period`` on the monotonic clock; each wait sleeps until the next
deadline (``time.sleep`` is an absolute-deadline ``clock_nanosleep`` under the hood, we
recompute the remainder each time). A deadline missed by more than a whole period is an
overrun: the schedule skips ahead rather than bursting to catch up.
"""

from __future__ import annotations

import time
from typing import NamedTuple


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
    """

    def __init__(self, period_s: float, spin_s: float = 0.0) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0 s, got {period_s!r}")
        self.period_ns = round(period_s * 1e9)
        self.spin_ns = round(spin_s * 1e9)
        self._next_ns = 0

    def start(self) -> None:
        """Set deadline 0 to now."""
        self._next_ns = time.monotonic_ns() + self.period_ns

    def wait(self) -> Tick:
        """Sleep until the next deadline and return how late the wake-up was."""
        deadline = self._next_ns
        now = time.monotonic_ns()
        remaining = deadline - now - self.spin_ns
        if remaining > 0:
            time.sleep(remaining / 1e9)
        if self.spin_ns:
            while time.monotonic_ns() < deadline:
                pass
        now = time.monotonic_ns()
        late = now - deadline
        skipped = 0
        if late >= self.period_ns:
            skipped = late // self.period_ns
            self._next_ns = deadline + (skipped + 1) * self.period_ns
        else:
            self._next_ns = deadline + self.period_ns
        return Tick(now / 1e9, late / 1e9, int(skipped))
