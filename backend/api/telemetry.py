"""Live telemetry to WebSocket clients: one poller per server, one bounded queue per client.

A daemon thread polls the controller's :class:`LiveSubscription` (already decimated to the live
rate by the controller's loop, ``backend/control/live.py``: the one place decimation happens),
turns the samples into column-wise batches and hands each to the event loop with
``call_soon_threadsafe``. There it is
put into every client's queue without waiting: a full queue drops its own oldest batch, so a
slow or dead client never stalls the poller, the other clients, or the control loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol


class SampleLike(Protocol):
    """What the hub reads from a controller ``LiveSample``."""

    @property
    def t(self) -> float: ...
    @property
    def phi_dot(self) -> float: ...
    @property
    def torque(self) -> float: ...
    @property
    def phase(self) -> int: ...
    @property
    def wall_time(self) -> float: ...


class SubscriptionLike(Protocol):
    def poll(self, timeout_s: float) -> Sequence[SampleLike]: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class Batch:
    """Decimated samples, column-wise: t (s), phi_dot (rad/s), torque (N·m), phase, wall_time."""

    t: list[float]
    phi_dot: list[float]
    torque: list[float]
    phase: list[int]
    wall_time: list[float]

    def as_message(self, dropped: int) -> dict[str, object]:
        return {
            "type": "telemetry",
            "t": self.t,
            "phi_dot": self.phi_dot,
            "torque": self.torque,
            "phase": self.phase,
            "wall_time": self.wall_time,
            "dropped": dropped,
        }

    @staticmethod
    def concat(batches: Sequence[Batch]) -> Batch:
        """One batch with the samples of ``batches`` in order (a lagging client's backlog)."""
        if len(batches) == 1:
            return batches[0]
        return Batch(
            t=[v for b in batches for v in b.t],
            phi_dot=[v for b in batches for v in b.phi_dot],
            torque=[v for b in batches for v in b.torque],
            phase=[v for b in batches for v in b.phase],
            wall_time=[v for b in batches for v in b.wall_time],
        )

    @staticmethod
    def of(samples: Sequence[SampleLike]) -> Batch:
        """The samples, column-wise."""
        return Batch(
            t=[float(s.t) for s in samples],
            phi_dot=[float(s.phi_dot) for s in samples],
            torque=[float(s.torque) for s in samples],
            phase=[int(s.phase) for s in samples],
            wall_time=[float(s.wall_time) for s in samples],
        )

    @functools.cached_property
    def _encoded_head(self) -> str:
        text = json.dumps(self.as_message(0), separators=(",", ":"))
        return text[: text.rindex('"dropped":')]

    def as_text(self, dropped: int) -> str:
        """:meth:`as_message` as JSON, encoded once per batch however many clients get it."""
        return f'{self._encoded_head}"dropped":{int(dropped)}}}'



@dataclass(eq=False)
class ClientQueue:
    """One WebSocket client's backlog; ``dropped`` counts batches it lost by lagging."""

    queue: asyncio.Queue[Batch] = field(default_factory=lambda: asyncio.Queue(32))
    dropped: int = 0

    async def next_message(self) -> str:
        """Wait for a batch; a backlog (after a stall) goes out as one message, not many."""
        batches = [await self.queue.get()]
        while not self.queue.empty():
            batches.append(self.queue.get_nowait())
        return Batch.concat(batches).as_text(self.dropped)

    def offer(self, batch: Batch) -> None:
        while True:
            try:
                self.queue.put_nowait(batch)
                return
            except asyncio.QueueFull:
                with contextlib.suppress(asyncio.QueueEmpty):
                    self.queue.get_nowait()
                    self.dropped += 1


class TelemetryHub:
    """Polls one subscription on a thread and fans batches out to client queues."""

    def __init__(self, subscription: SubscriptionLike, queue_batches: int) -> None:
        self._subscription = subscription
        self._queue_batches = queue_batches
        self._clients: set[ClientQueue] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._thread = threading.Thread(target=self._run, name="telemetry-hub", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._subscription.close()

    def connect(self) -> ClientQueue:
        client = ClientQueue(asyncio.Queue(self._queue_batches))
        self._clients.add(client)
        return client

    def disconnect(self, client: ClientQueue) -> None:
        self._clients.discard(client)

    @property
    def client_count(self) -> int:
        return len(self._clients)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                samples = self._subscription.poll(0.05)
            except Exception:  # a closed subscription ends the poller, nothing else
                return
            batch = Batch.of(samples) if samples else None
            if batch is not None and self._loop is not None and self._clients:
                try:
                    self._loop.call_soon_threadsafe(self._fan_out, batch)
                except RuntimeError:  # loop closed during shutdown
                    return

    def _fan_out(self, batch: Batch) -> None:
        for client in list(self._clients):
            client.offer(batch)
