import threading
import time

import numpy as np

from backend.control.telemetry import LiveBroadcaster, LiveSample, TrialRecorder


def live(i: int) -> LiveSample:
    return LiveSample(i * 0.01, 0.1, 0.0, 0.2, 0.05, 1, time.time())


def test_recorder_keeps_rows_then_truncates() -> None:
    recorder = TrialRecorder("k", capacity=3)
    for i in range(5):
        recorder.append(i * 0.001, 0.1 * i, 1.0, 0.01, 0.5, 0.2, i % 2, 7)
    recording = recorder.recording()
    assert recording.truncated and len(recording) == 3
    np.testing.assert_allclose(recording.columns["phi"], [0.0, 0.1, 0.2])
    assert recording.columns["phase"].tolist() == [0, 1, 0]
    assert recording.columns["flags"].dtype == np.uint32


def test_decimation_and_batching() -> None:
    broadcaster = LiveBroadcaster(decimation=10, batch_size=5)
    subscription = broadcaster.subscribe()
    for i in range(100):
        if broadcaster.wants_sample():
            broadcaster.offer(live(i))
    samples = subscription.poll(0.0)
    assert len(samples) == 10  # 100 ticks / 10 → 10 samples, in 2 batches of 5


def test_slow_subscriber_drops_its_own_oldest_batches_only() -> None:
    broadcaster = LiveBroadcaster(decimation=1, batch_size=2)
    slow = broadcaster.subscribe(max_batches=3)
    fast = broadcaster.subscribe(max_batches=100)
    for i in range(20):
        broadcaster.offer(live(i))
    got = slow.poll(0.0)
    assert slow.dropped == 14 and len(got) == 6
    assert [round(s.t / 0.01) for s in got] == list(range(14, 20))
    assert fast.dropped == 0 and len(fast.poll(0.0)) == 20


def test_poll_waits_for_a_batch_and_times_out() -> None:
    broadcaster = LiveBroadcaster(decimation=1, batch_size=1)
    subscription = broadcaster.subscribe()
    start = time.monotonic()
    assert subscription.poll(0.05) == []
    assert time.monotonic() - start >= 0.04
    timer = threading.Timer(0.05, lambda: broadcaster.offer(live(1)))
    timer.start()
    assert len(subscription.poll(2.0)) == 1
    timer.join()


def test_closed_subscription_stops_receiving() -> None:
    broadcaster = LiveBroadcaster(decimation=1, batch_size=1)
    subscription = broadcaster.subscribe()
    subscription.close()
    broadcaster.offer(live(1))
    assert subscription.poll(0.0) == [] and broadcaster.subscriber_count == 0
