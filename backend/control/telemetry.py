"""Telemetry of the control loop: the full-rate trial recording and the decimated live stream.

* :class:`TrialRecorder` preallocates numpy columns for ``max_trial_s`` at the loop rate; the
  loop writes one row per tick; past capacity it stops and marks the recording truncated.
* :class:`LiveBroadcaster` hands batches of :class:`LiveSample` to any number of
  :class:`LiveSubscription`. Publishing appends to each subscriber's bounded deque and sets an
  event: it never waits for a subscriber. A slow subscriber loses its own oldest batches and
  counts them in ``dropped``.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class TrialRecording:
    """A trial's full-rate telemetry.

    Attributes:
        trial_key: the key given to ``start_trial``.
        columns: ``t`` (device s), ``phi`` (rad), ``phi_dot`` (rad/s), ``theta`` (rad),
            ``torque`` (presented T, N·m), ``command`` (A), ``phase`` (int8, 1 stick, 0 slip),
            ``flags`` (uint32, :class:`~backend.control.supervisor.ControlFlag` bits).
        truncated: the trial outlasted the buffer; the rows stop at its capacity.
    """

    trial_key: str
    columns: dict[str, npt.NDArray[np.generic]]
    truncated: bool

    def __len__(self) -> int:
        return len(self.columns["t"])


class TrialRecorder:
    """Preallocated full-rate columns for one trial. Written by the loop thread only."""

    def __init__(self, trial_key: str, capacity: int) -> None:
        self.trial_key = trial_key
        self.capacity = capacity
        self._t = np.zeros(capacity)
        self._phi = np.zeros(capacity)
        self._phi_dot = np.zeros(capacity)
        self._theta = np.zeros(capacity)
        self._torque = np.zeros(capacity)
        self._command = np.zeros(capacity)
        self._phase = np.zeros(capacity, dtype=np.int8)
        self._flags = np.zeros(capacity, dtype=np.uint32)
        self.rows = 0
        self.truncated = False

    def append(
        self,
        t: float,
        phi: float,
        phi_dot: float,
        theta: float,
        torque: float,
        command: float,
        phase: int,
        flags: int,
    ) -> None:
        i = self.rows
        if i >= self.capacity:
            self.truncated = True
            return
        self._t[i] = t
        self._phi[i] = phi
        self._phi_dot[i] = phi_dot
        self._theta[i] = theta
        self._torque[i] = torque
        self._command[i] = command
        self._phase[i] = phase
        self._flags[i] = flags
        self.rows = i + 1

    def recording(self) -> TrialRecording:
        """Copies of the filled rows (call once the loop has stopped writing)."""
        n = self.rows
        columns: dict[str, npt.NDArray[np.generic]] = {
            "t": self._t[:n].copy(),
            "phi": self._phi[:n].copy(),
            "phi_dot": self._phi_dot[:n].copy(),
            "theta": self._theta[:n].copy(),
            "torque": self._torque[:n].copy(),
            "command": self._command[:n].copy(),
            "phase": self._phase[:n].copy(),
            "flags": self._flags[:n].copy(),
        }
        return TrialRecording(self.trial_key, columns, self.truncated)


class LiveSample(NamedTuple):
    """One decimated sample of the live stream.

    Attributes:
        t: device time [s]. phi: φ [rad]. phi_dot: φ̇ [rad/s]. torque: presented T [N·m].
        command: motor current command [A]. phase: 1 stick, 0 slip.
        wall_time: ``time.time()`` when the controller produced it [s].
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

    def __init__(self, broadcaster: LiveBroadcaster, max_batches: int) -> None:
        if max_batches < 1:
            raise ValueError(f"max_batches must be ≥ 1, got {max_batches!r}")
        self._broadcaster = broadcaster
        self._batches: deque[tuple[LiveSample, ...]] = deque(maxlen=max_batches)
        self._event = threading.Event()
        self.dropped = 0
        self.closed = False

    def _push(self, batch: tuple[LiveSample, ...]) -> None:
        # Called from the loop thread: append (dropping our own oldest batch) and signal.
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
        self._broadcaster._remove(self)
        self._event.set()


class LiveBroadcaster:
    """Decimates loop rows into batches and fans them out. ``offer`` is for the loop thread."""

    def __init__(self, decimation: int, batch_size: int) -> None:
        self.decimation = max(1, decimation)
        self.batch_size = max(1, batch_size)
        self._subscribers: tuple[LiveSubscription, ...] = ()
        self._lock = threading.Lock()  # guards subscribe/close only, never the loop
        self._batch: list[LiveSample] = []
        self._count = 0

    def subscribe(self, max_batches: int = 64) -> LiveSubscription:
        subscription = LiveSubscription(self, max_batches)
        with self._lock:
            self._subscribers = (*self._subscribers, subscription)
        return subscription

    def _remove(self, subscription: LiveSubscription) -> None:
        with self._lock:
            self._subscribers = tuple(s for s in self._subscribers if s is not subscription)

    @property
    def subscriber_count(self) -> int:
        return len(self._subscribers)

    def wants_sample(self) -> bool:
        """True on the ticks that feed the live stream (cheap test for the loop)."""
        self._count += 1
        if self._count >= self.decimation:
            self._count = 0
            return True
        return False

    def offer(self, sample: LiveSample) -> None:
        """Add one decimated sample; publish when a batch is full."""
        batch = self._batch
        batch.append(sample)
        if len(batch) >= self.batch_size:
            self._batch = []
            frozen = tuple(batch)
            for subscription in self._subscribers:
                subscription._push(frozen)

    def close_all(self) -> None:
        for subscription in self._subscribers:
            subscription.close()
