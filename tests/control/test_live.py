"""The live stream: the one decimator (on the loop's clock) and the one fan-out class."""

import threading
import time

import numpy as np
import pytest

from backend.control.live import LiveDecimator, LiveFanout, LiveSample


def live(i: int) -> LiveSample:
    return LiveSample(i * 0.01, 0.1, 0.0, 0.2, 0.05, 1, 1000.0 + i)


def kept_times(decimator: LiveDecimator, times: list[float]) -> list[float]:
    return [t for t in times if decimator.due(t)]


def test_decimation_keeps_one_tick_per_live_period_on_a_grid() -> None:
    decimator = LiveDecimator(200.0, 2, LiveFanout(), tick_s=0.001)
    kept = kept_times(decimator, [i * 0.001 for i in range(1000)])
    assert len(kept) == 200
    np.testing.assert_allclose(np.diff(kept), 0.005, atol=1e-12)


def test_ticks_jittering_around_the_grid_are_not_thinned() -> None:
    decimator = LiveDecimator(200.0, 2, LiveFanout(), tick_s=0.001)
    jitter = [0.0, -0.0004, 0.0003, -0.0002, 0.0]
    ticks = [i * 0.001 + jitter[i % 5] for i in range(1000)]
    assert len(kept_times(decimator, ticks)) == 200


def test_a_stall_restarts_the_grid_at_the_late_tick() -> None:
    decimator = LiveDecimator(100.0, 1, LiveFanout())
    assert kept_times(decimator, [0.0, 0.005, 0.01, 0.5, 0.505, 0.51]) == [0.0, 0.01, 0.5, 0.51]


def test_full_batches_are_published() -> None:
    fanout = LiveFanout()
    subscription = fanout.subscribe()
    decimator = LiveDecimator(100.0, 5, fanout)
    for i in range(12):
        decimator.offer(live(i))
    assert [round(s.t / 0.01) for s in subscription.poll(0.0)] == list(range(10))


def test_slow_subscriber_drops_its_own_oldest_batches_only() -> None:
    fanout = LiveFanout()
    slow = fanout.subscribe(max_batches=3)
    fast = fanout.subscribe(max_batches=100)
    for i in range(0, 20, 2):
        fanout.publish((live(i), live(i + 1)))
    got = slow.poll(0.0)
    assert slow.dropped == 14 and len(got) == 6
    assert [round(s.t / 0.01) for s in got] == list(range(14, 20))
    assert fast.dropped == 0 and len(fast.poll(0.0)) == 20


@pytest.mark.realtime
def test_poll_waits_for_a_batch_and_times_out() -> None:
    fanout = LiveFanout()
    subscription = fanout.subscribe()
    start = time.monotonic()
    assert subscription.poll(0.05) == []
    assert time.monotonic() - start >= 0.04
    timer = threading.Timer(0.05, lambda: fanout.publish((live(1),)))
    timer.start()
    assert len(subscription.poll(2.0)) == 1
    timer.join()


def test_closed_subscription_stops_receiving() -> None:
    fanout = LiveFanout()
    subscription = fanout.subscribe()
    subscription.close()
    fanout.publish((live(1),))
    assert subscription.poll(0.0) == [] and fanout.subscriber_count == 0


def test_the_quiet_window_is_exactly_where_due_says_no() -> None:
    """The loop skips ``due`` for a time in [quiet_from, quiet_until): there ``due`` is False
    and changes nothing, and everywhere else it is True (jitter, stalls, a clock gone back)."""
    rng = np.random.default_rng(11)
    decimator = LiveDecimator(200.0, 4, LiveFanout(), tick_s=0.001)
    t = 100.0
    kept = 0
    for i in range(5000):
        t += 0.001 + rng.uniform(-0.0006, 0.0006)
        t += 0.3 if i % 997 == 0 else -2.0 if i == 2500 else 0.0
        quiet = decimator.quiet_from <= t < decimator.quiet_until
        before = (decimator.quiet_from, decimator.quiet_until)
        due = decimator.due(t)
        assert due is not quiet, (i, t)
        if quiet:
            assert (decimator.quiet_from, decimator.quiet_until) == before
        kept += due
    assert 900 < kept < 1100  # about one tick in five kept
