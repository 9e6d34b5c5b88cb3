"""Fan-out to WebSocket clients: per-client bounded queues, a stuck client never stalls the
others. (Decimation happens once, in the controller's loop: tests/control/test_live.py.)"""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Sequence
from typing import NamedTuple

from backend.api.telemetry import Batch, ClientQueue, TelemetryHub


class FakeSample(NamedTuple):
    t: float
    phi_dot: float
    torque: float
    phase: int
    wall_time: float


def samples(t0: float, n: int, dt: float = 0.001) -> list[FakeSample]:
    return [FakeSample(t0 + i * dt, 1.0, 0.5, i % 2, 1000.0 + i) for i in range(n)]


def _batch(i: int) -> Batch:
    return Batch([float(i)], [0.0], [0.0], [0], [0.0])


def test_a_full_client_queue_drops_its_oldest_batches() -> None:
    async def scenario() -> tuple[list[float], int]:
        client = ClientQueue(asyncio.Queue(3))
        for i in range(10):
            client.offer(_batch(i))
        kept = [client.queue.get_nowait().t[0] for _ in range(3)]
        return kept, client.dropped

    kept, dropped = asyncio.run(scenario())
    assert kept == [7.0, 8.0, 9.0]
    assert dropped == 7


class ScriptedSubscription:
    """Hands out numbered batches as fast as the hub polls."""

    def __init__(self) -> None:
        self.t = 0.0
        self.closed = threading.Event()

    def poll(self, timeout_s: float) -> Sequence[FakeSample]:
        if self.closed.is_set():
            raise RuntimeError("closed")
        batch = samples(self.t, 10, dt=0.001)
        self.t += 0.01
        self.closed.wait(0.002)
        return batch

    def close(self) -> None:
        self.closed.set()


def test_hub_feeds_a_live_client_while_another_never_reads() -> None:
    async def scenario() -> tuple[int, int, int]:
        subscription = ScriptedSubscription()
        hub = TelemetryHub(subscription, queue_batches=4)
        stuck = hub.connect()
        live = hub.connect()
        hub.start(asyncio.get_running_loop())
        received = 0
        try:
            async with asyncio.timeout(20.0):
                while received < 50:
                    batch = await live.queue.get()
                    received += len(batch.t)
        finally:
            hub.stop()
        return received, stuck.queue.qsize(), stuck.dropped

    received, stuck_backlog, stuck_dropped = asyncio.run(scenario())
    assert received >= 50
    assert stuck_backlog == 4  # bounded: never more than its queue
    assert stuck_dropped > 0


def test_samples_become_one_column_wise_batch_whole() -> None:
    batch = Batch.of(samples(0.0, 3))
    assert batch.t == [0.0, 0.001, 0.002] and batch.phase == [0, 1, 0]
    assert batch.wall_time == [1000.0, 1001.0, 1002.0]


def test_batch_text_is_the_message_as_json_with_the_clients_drop_count() -> None:
    batch = Batch([0.5, 0.51], [1.0, -2.0], [0.1, 0.2], [1, 0], [10.0, 10.01])
    assert json.loads(batch.as_text(7)) == batch.as_message(7)
    assert json.loads(batch.as_text(0))["dropped"] == 0


def test_a_backlog_goes_out_as_one_message_in_order() -> None:
    async def scenario() -> tuple[dict[str, object], dict[str, object]]:
        client = ClientQueue(asyncio.Queue(8))
        for i in range(3):
            client.offer(_batch(i))
        backlog = json.loads(await client.next_message())
        client.offer(_batch(7))
        single = json.loads(await client.next_message())
        return backlog, single

    backlog, single = asyncio.run(scenario())
    assert backlog["t"] == [0.0, 1.0, 2.0]
    assert single["t"] == [7.0]
