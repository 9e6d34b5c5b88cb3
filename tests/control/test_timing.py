import bisect
import math
import random

import pytest

from backend.control.timing import PERIOD_BIN_FACTORS, LoopTiming


def test_percentiles_rate_and_histogram_from_known_ticks() -> None:
    timing = LoopTiming(0.001, window=1000)
    now = 0.0
    for i in range(1000):
        now += 0.001 if i % 100 else 0.004  # every 100th period is 4 ms
        lateness = 0.003 if i % 100 == 0 else 0.0001
        timing.record(now, lateness, 2 if i % 100 == 0 else 0)
    snap = timing.snapshot()
    assert snap.lateness_p50_ms == pytest.approx(0.1)
    assert snap.lateness_max_ms == pytest.approx(3.0)
    assert snap.overruns == 20
    assert snap.ticks == 1000
    assert snap.loop_rate_hz == pytest.approx(999 / (now - 0.004), rel=1e-6)
    histogram = dict(snap.period_histogram)
    assert histogram[1.05] == 990  # 0.95–1.05 ms bin (the first tick has no period)
    assert histogram[5.0] == 9  # 3–5 ms bin: ticks 100, 200, …, 900
    assert sum(histogram.values()) == 999


def test_window_keeps_only_recent_ticks() -> None:
    timing = LoopTiming(0.001, window=10)
    for i in range(100):
        timing.record(i * 0.001, 0.005 if i < 90 else 0.0, 0)
    assert timing.snapshot().lateness_max_ms == 0.0


def test_empty_snapshot_is_zero() -> None:
    snap = LoopTiming(0.001).snapshot()
    assert snap.loop_rate_hz == 0.0 and snap.ticks == 0


def test_a_period_on_a_bin_edge_falls_in_the_bin_it_closes() -> None:
    """The on-time bin is tested before any search: a period equal to an edge still counts in
    the bin that edge closes (as a search of the edges puts it), either side of on time."""
    period = 0.001
    for factor, closes, after in ((0.95, 0.95, 1.05), (1.05, 1.05, 1.1), (1.1, 1.1, 1.2)):
        edge = factor * period
        for measured, bin_edge in ((edge, closes), (math.nextafter(edge, 1.0), after)):
            timing = LoopTiming(period)
            timing.record(0.0, 0.0, 0)
            timing.record(measured, 0.0, 0)  # one period: exactly ``measured``
            histogram = dict(timing.snapshot().period_histogram)
            assert histogram[bin_edge] == 1 and sum(histogram.values()) == 1, (factor, measured)


def test_the_histogram_binned_in_batches_counts_each_period_where_a_search_puts_it() -> None:
    """Periods binned when the ring fills and, for a snapshot, since: at every snapshot the
    histogram equals each period so far put in its bin by ``bisect`` over the edges (periods
    on the edges, on time, late, early and far overrun), across several fillings."""
    period = 0.001
    edges = [factor * period for factor in PERIOD_BIN_FACTORS]
    timing = LoopTiming(period, window=37)
    rng = random.Random(5)
    expected = [0] * len(edges)
    now = 12.5
    for i in range(500):
        step = rng.choice([period, edges[3], edges[4], math.nextafter(edges[4], 1.0), 0.0004,
                           0.0031, 0.012, rng.uniform(0.0002, 0.004)])  # fmt: skip
        previous, now = now, now + step
        assert timing.record(now, 0.0, 0) == (period if i == 0 else now - previous)
        if i:
            expected[bisect.bisect_left(edges, now - previous)] += 1
        if i % 23 == 0 or i % 37 in (0, 36):
            counts = [count for _, count in timing.snapshot().period_histogram]
            assert counts == expected, i
    assert sum(expected) == 499
