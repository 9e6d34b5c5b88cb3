"""The replies a :class:`~backend.hardware.serial_device.SerialDevice` waits for.

The reader thread files each REPLY and MODEL_REPLY by its message type and sequence number;
the thread that sent a request waits for its own, re-sending the frame a bounded number of
times. Only the last :data:`KEPT` replies are kept, so a reply nobody waits for cannot grow
the table.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Final, TypeVar

from backend.hardware.device import DeviceError
from backend.hardware.protocol import ModelReply, Reply

R = TypeVar("R", Reply, ModelReply)

#: How long one attempt waits for its reply [s], and how many attempts a request makes.
REPLY_TIMEOUT_S: Final = 0.25
REPLY_ATTEMPTS: Final = 4
#: Replies kept for their requesters.
KEPT: Final = 64


class Replies:
    """Replies by (message type, sequence number); filed by the reader, taken by requesters."""

    def __init__(self) -> None:
        self._replies: dict[tuple[type, int], Reply | ModelReply] = {}
        self._event = threading.Event()

    def put(self, reply: Reply | ModelReply) -> None:
        """File ``reply`` (the reader thread)."""
        self._replies[(type(reply), reply.seq)] = reply
        if len(self._replies) > KEPT:
            self._replies.pop(next(iter(self._replies)))
        self._event.set()

    def request(
        self, write: Callable[[bytes], None], frame: bytes, expect: type[R], seq: int, what: str
    ) -> R:
        """Write ``frame`` and wait for the ``expect`` reply numbered ``seq``, re-sending it up
        to :data:`REPLY_ATTEMPTS` times; :class:`DeviceError` naming ``what`` if none comes."""
        for _ in range(REPLY_ATTEMPTS):
            self._event.clear()
            write(frame)
            deadline = time.monotonic() + REPLY_TIMEOUT_S
            while time.monotonic() < deadline:
                reply = self._replies.pop((expect, seq), None)
                if isinstance(reply, expect):
                    return reply
                self._event.wait(0.01)
        raise DeviceError(
            f"{what}: no reply after {REPLY_ATTEMPTS} attempts "
            f"({REPLY_TIMEOUT_S * 1000:.0f} ms each)"
        )
