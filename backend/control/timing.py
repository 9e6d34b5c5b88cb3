"""Live timing statistics of a fixed-rate loop: period histogram, lateness percentiles,
overruns and the achieved rate.

The loop thread calls :meth:`LoopTiming.record` (two list stores and a counter, no locks, no
search for a period on time); any thread calls :meth:`LoopTiming.snapshot`, which copies the
ring and computes the numbers off the hot path. A torn read during a snapshot can at worst mix
one old and one new value.
"""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np

#: Period histogram bin upper edges as multiples of the nominal period (last bin is open).
PERIOD_BIN_FACTORS = (0.5, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.5, 2.0, 3.0, 5.0, 10.0, float("inf"))


class TimingSnapshot(NamedTuple):
    """Numbers over the recent window (lateness in ms) and since the start (counts)."""

    loop_rate_hz: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_p999_ms: float
    lateness_max_ms: float
    overruns: int
    ticks: int
    period_histogram: tuple[tuple[float, int], ...]


class LoopTiming:
    """Ring of the last ``window`` ticks plus running counts.

    Args:
        period_s: the nominal period [s].
        window: how many recent ticks the percentiles and the rate cover.
    """

    def __init__(self, period_s: float, window: int = 10_000) -> None:
        self.period_s = period_s
        self.window = window
        self._edges = [factor * period_s for factor in PERIOD_BIN_FACTORS]
        self._counts = [0] * len(self._edges)
        # The bin a period on time falls in, tested by two comparisons before any search.
        self._nominal = bisect.bisect_left(self._edges, period_s)
        self._nominal_low = self._edges[self._nominal - 1] if self._nominal else -math.inf
        self._nominal_high = self._edges[self._nominal]
        self._lateness = [0.0] * window
        self._times = [0.0] * window
        self._index = 0
        self._ticks = 0
        self.overruns = 0
        self._previous: float | None = None

    def record(self, now: float, lateness: float, skipped: int) -> float:
        """Record one tick at ``now`` [s]; returns the measured period [s] (nominal first)."""
        index = self._index
        self._lateness[index] = lateness
        self._times[index] = now
        index += 1
        self._index = 0 if index == self.window else index
        self._ticks += 1
        if skipped:
            self.overruns += skipped
        previous = self._previous
        self._previous = now
        if previous is None:
            return self.period_s
        period = now - previous
        if self._nominal_low < period <= self._nominal_high:
            self._counts[self._nominal] += 1
        else:
            self._counts[bisect.bisect_left(self._edges, period)] += 1
        return period

    def snapshot(self) -> TimingSnapshot:
        ticks = self._ticks
        n = min(ticks, self.window)
        lateness = np.array(self._lateness[:n])
        times = np.array(self._times[:n])
        histogram = tuple(
            (round(edge * 1e3, 4), count)
            for edge, count in zip(self._edges, list(self._counts), strict=True)
        )
        if n < 2:
            return TimingSnapshot(0.0, 0.0, 0.0, 0.0, 0.0, self.overruns, ticks, histogram)
        span = float(times.max() - times.min())
        rate = (n - 1) / span if span > 0 else 0.0
        p50, p99, p999 = np.percentile(lateness, [50.0, 99.0, 99.9]) * 1e3
        return TimingSnapshot(
            loop_rate_hz=float(rate),
            lateness_p50_ms=float(p50),
            lateness_p99_ms=float(p99),
            lateness_p999_ms=float(p999),
            lateness_max_ms=float(lateness.max() * 1e3),
            overruns=self.overruns,
            ticks=ticks,
            period_histogram=histogram,
        )
