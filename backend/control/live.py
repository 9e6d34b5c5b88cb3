"""The decimated live stream: one decimator in the loop, one fan-out class.

* :class:`LiveDecimator` keeps one loop tick per ``1/live_rate_hz`` s of device time (the
  simulated device's time is the loop's clock). It is the only decimation between the 1 kHz
  loop and a browser.
* :class:`LiveFanout` hands batches of :class:`LiveSample` to any number of
  :class:`LiveSubscription`. The thread controller's loop publishes into one; the process
  controller's parent republishes the batches its child sent into another of the same class.
  Publishing appends to each subscriber's bounded deque and sets an event: it never waits for a
  subscriber. A slow subscriber loses its own oldest batches and counts them in ``dropped``.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import NamedTuple


class LiveSample(NamedTuple):
    """One decimated sample of the live stream.

    Attributes:
        t: device time [s]. phi: φ [rad]. phi_dot: φ̇ [rad/s]. torque: presented T [N·m].
        command: motor current command [A]. phase: 1 stick, 0 slip (0 between trials).
        wall_time: the loop clock's wall time when the controller produced it [s since epoch].
    """

    t: float
    phi: float
    phi_dot: float
    torque: float
    command: float
    phase: int
    wall_time: float


class LiveSubscription:
    """One consumer's bounded queue of live batches. Thread-safe.

    ``dropped`` counts the samples this subscriber lost because it fell behind.
    """

    def __init__(self, fanout: LiveFanout, max_batches: int) -> None:
        if max_batches < 1:
            raise ValueError(f"max_batches must be ≥ 1, got {max_batches!r}")
        self._fanout = fanout
        self._batches: deque[tuple[LiveSample, ...]] = deque(maxlen=max_batches)
        self._event = threading.Event()
        self.dropped = 0
        self.closed = False

    def push(self, batch: tuple[LiveSample, ...]) -> None:
        """Append a batch, dropping this subscriber's own oldest one if full; never waits."""
        batches = self._batches
        if len(batches) == batches.maxlen:
            self.dropped += len(batches[0])
        batches.append(batch)
        self._event.set()

    def _drain(self) -> list[LiveSample]:
        out: list[LiveSample] = []
        batches = self._batches
        while True:
            try:
                out.extend(batches.popleft())
            except IndexError:
                return out

    def poll(self, timeout_s: float) -> list[LiveSample]:
        """Everything received since the last poll, waiting up to ``timeout_s`` for something."""
        samples = self._drain()
        if samples or self.closed:
            return samples
        self._event.clear()
        samples = self._drain()
        if samples:
            return samples
        self._event.wait(timeout_s)
        return self._drain()

    def close(self) -> None:
        """Stop receiving; wakes a waiting ``poll``."""
        self.closed = True
        self._fanout.remove(self)
        self._event.set()


class LiveFanout:
    """Subscriptions and the batches published to them. ``publish`` never blocks."""

    def __init__(self) -> None:
        self._subscribers: tuple[LiveSubscription, ...] = ()
        self._lock = threading.Lock()  # guards subscribe/remove only, never publish

    def subscribe(self, max_batches: int = 64) -> LiveSubscription:
        subscription = LiveSubscription(self, max_batches)
        with self._lock:
            self._subscribers = (*self._subscribers, subscription)
        return subscription

    def remove(self, subscription: LiveSubscription) -> None:
        with self._lock:
            self._subscribers = tuple(s for s in self._subscribers if s is not subscription)

    @property
    def subscriber_count(self) -> int:
        return len(self._subscribers)

    def publish(self, batch: tuple[LiveSample, ...]) -> None:
        for subscription in self._subscribers:
            subscription.push(batch)

    def close_all(self) -> None:
        for subscription in self._subscribers:
            subscription.close()


class LiveDecimator:
    """Keeps one tick per ``1/rate_hz`` s of (device) time and batches the kept samples.

    The kept ticks stay on a grid (no drift); a tick up to half a loop period (at most a
    quarter live period) early still counts as on time, so a loop whose ticks jitter around the
    grid is not thinned to every other one. After a stall of more than a live period the grid
    restarts at the late tick, and a clock that jumps back (a device reconnected) restarts it.

    Args:
        rate_hz: live samples per second of loop time [Hz].
        batch_size: samples per published batch.
        fanout: where full batches go.
        tick_s: the loop period [s].
    """

    def __init__(
        self, rate_hz: float, batch_size: int, fanout: LiveFanout, tick_s: float = 0.001
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0 Hz, got {rate_hz!r}")
        self.period_s = 1.0 / rate_hz
        self._slack_s = min(0.25 * self.period_s, 0.5 * tick_s)
        self.batch_size = max(1, batch_size)
        self.fanout = fanout
        self._next_s: float | None = None
        #: ``due`` is False (and changes nothing) for any ``now_s`` in [quiet_from, quiet_until):
        #: the loop tests this first and skips the call on the ticks between kept ones.
        self.quiet_from = math.inf
        self.quiet_until = -math.inf
        self._batch: list[LiveSample] = []

    def due(self, now_s: float) -> bool:
        """True if the tick whose sample was taken at ``now_s`` [s] feeds the live stream."""
        due = self._next_s
        if due is None or now_s >= due + self.period_s or now_s < due - 1.0:
            due = now_s + self.period_s
        elif now_s >= due - self._slack_s:
            due += self.period_s
        else:
            return False
        self._next_s = due
        self.quiet_from = due - 1.0
        self.quiet_until = due - self._slack_s
        return True

    def offer(self, sample: LiveSample) -> None:
        """Add one kept sample; publish when a batch is full."""
        batch = self._batch
        batch.append(sample)
        if len(batch) >= self.batch_size:
            self._batch = []
            self.fanout.publish(tuple(batch))
