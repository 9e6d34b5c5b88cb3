"""Live timing statistics of a fixed-rate loop: period histogram, lateness percentiles,
overruns and the achieved rate.

The loop thread calls :meth:`LoopTiming.record` (two list stores and a counter, no locks; the
periods are binned once per ``window`` ticks); any thread calls :meth:`LoopTiming.snapshot`,
which copies the ring and computes the numbers off the hot path. A torn read during a snapshot
can at worst mix one old and one new value.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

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

    The period histogram is binned in batches off the hot path: each time the ring fills, its
    periods (the differences of consecutive tick times, as :meth:`record` returns them) are
    binned at once; a snapshot bins the ticks since then on its copy, so it counts every
    period to date, each in the bin a search of the edges gives it.

    Args:
        period_s: the nominal period [s].
        window: how many recent ticks the percentiles and the rate cover.
    """

    def __init__(self, period_s: float, window: int = 10_000) -> None:
        self.period_s = period_s
        self.window = window
        self._edges = np.array([factor * period_s for factor in PERIOD_BIN_FACTORS])
        #: Periods binned when the ring last filled (the later ones are in the ring).
        self._counts = np.zeros(len(self._edges), dtype=np.int64)
        #: The time of the tick before the ring's first unbinned one (None before any).
        self._binned_before: float | None = None
        #: Times the ring was binned (a snapshot taken across a binning tries again).
        self._binnings = 0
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
        if index == self.window:
            self._bin_ring()
            index = 0
        self._index = index
        self._ticks += 1
        if skipped:
            self.overruns += skipped
        previous = self._previous
        self._previous = now
        if previous is None:
            return self.period_s
        return now - previous

    def _periods(self, times: list[float], before: float | None) -> npt.NDArray[np.float64]:
        """The periods ending at ``times`` (consecutive ticks), the first after ``before``."""
        ticks = np.array(times if before is None else [before, *times])
        return np.diff(ticks)

    def _binned(self, periods: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
        """Each edge's count of ``periods``: the bin ``bisect_left`` of the edges gives."""
        found = np.searchsorted(self._edges, periods, side="left")
        return np.bincount(found, minlength=len(self._edges)).astype(np.int64)

    def _bin_ring(self) -> None:
        """The ring is full: bin its periods (the loop thread, once per ``window`` ticks)."""
        times = self._times
        self._counts = self._counts + self._binned(self._periods(times, self._binned_before))
        self._binned_before = times[-1]
        self._binnings += 1

    def _histogram_counts(self) -> tuple[npt.NDArray[np.int64], int]:
        """Every period's bin count to date, and the ticks (for any thread)."""
        for _ in range(3):
            binnings = self._binnings
            counts, before, index, ticks = (
                self._counts, self._binned_before, self._index, self._ticks,
            )  # fmt: skip
            pending = self._times[:index]
            if binnings == self._binnings:
                break
        return counts + self._binned(self._periods(pending, before)), ticks

    def snapshot(self) -> TimingSnapshot:
        counts, ticks = self._histogram_counts()
        n = min(ticks, self.window)
        lateness = np.array(self._lateness[:n])
        times = np.array(self._times[:n])
        histogram = tuple(
            (round(float(edge) * 1e3, 4), int(count))
            for edge, count in zip(self._edges, counts, strict=True)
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
