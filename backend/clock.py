"""Time enters the control path through one clock object.

The simulated device, the deadline scheduler, the controller loop, the safety supervisor's
staleness check, the calibration sweep and the live stream read time only from a :class:`Clock`.
Serving uses :class:`RealClock` (the monotonic clock and ``time.sleep``); tests use
:class:`VirtualClock`, whose ``sleep_until`` simply moves time forward, so a loop stepped by the
test runs a 60 s trial without waiting and produces the same trace, to the bit, every run.

The model (``backend/model``) never imports this module: it gets time and period passed in.
"""

from __future__ import annotations

import time
from typing import Final, Protocol, runtime_checkable

#: Nanoseconds per second.
NS_PER_S: Final = 1_000_000_000


@runtime_checkable
class Clock(Protocol):
    """A monotonic time source that can wait.

    Only one thread steps a :class:`VirtualClock`; a :class:`RealClock` may be shared.
    """

    def monotonic_ns(self) -> int:
        """Monotonic time [ns]; only differences mean anything."""
        ...

    def sleep_until(self, deadline_ns: int) -> None:
        """Return once ``monotonic_ns() >= deadline_ns`` (at once if it already is)."""
        ...

    def wall_time(self) -> float:
        """Seconds since the Unix epoch, for display and log lines only (never for control)."""
        ...


class RealClock:
    """The process's monotonic clock; ``sleep_until`` sleeps the calling thread."""

    def monotonic_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_until(self, deadline_ns: int) -> None:
        remaining = deadline_ns - time.monotonic_ns()
        while remaining > 0:
            time.sleep(remaining / NS_PER_S)
            remaining = deadline_ns - time.monotonic_ns()

    def wall_time(self) -> float:
        return time.time()


class VirtualClock:
    """Time that moves only when told to: by ``sleep_until`` or ``advance``.

    Deterministic and single-threaded: whoever sleeps on it advances it, so a loop that sleeps
    to its next deadline is stepped by calling its body, not by a thread racing a fake clock.

    Args:
        start_ns: the initial monotonic time [ns] (any value; only differences matter).
        epoch_s: the wall time [s since the epoch] at ``start_ns``.
    """

    def __init__(self, start_ns: int = 1_000 * NS_PER_S, epoch_s: float = 1.7e9) -> None:
        self._now_ns = start_ns
        self._start_ns = start_ns
        self._epoch_s = epoch_s

    def monotonic_ns(self) -> int:
        return self._now_ns

    def sleep_until(self, deadline_ns: int) -> None:
        if deadline_ns > self._now_ns:
            self._now_ns = deadline_ns

    def advance(self, seconds: float) -> None:
        """Move time forward by ``seconds`` (≥ 0) without running anything: a host stall."""
        if seconds < 0:
            raise ValueError(f"a clock cannot go back: advance({seconds!r} s)")
        self._now_ns += round(seconds * NS_PER_S)

    def wall_time(self) -> float:
        return self._epoch_s + (self._now_ns - self._start_ns) / NS_PER_S


#: The clock used when none is given.
REAL_CLOCK: Final = RealClock()


def now_s(clock: Clock) -> float:
    """``clock``'s monotonic time in seconds."""
    return clock.monotonic_ns() / NS_PER_S
