"""SerialDevice over a ``socket://`` URL against a scripted firmware: wire transcripts.

Each transcript step is (the message the host must send, the messages the firmware answers).
The helper asserts every step was exchanged in order and all were used up.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import pytest

from backend.hardware.device import Command
from backend.hardware.profile import ProfileError, load_profile
from backend.hardware.protocol import (
    PROTOCOL_VERSION,
    CommandFlag,
    CommandMessage,
    FrameDecoder,
    Hello,
    HelloRequest,
    Message,
    SampleMessage,
    encode,
)
from backend.hardware.serial_device import SerialDevice
from tests.utils.waiting import wait_for

PROFILE = load_profile()
HELLO = Hello(
    PROFILE.device_id,
    (1, 0, 0),
    PROFILE.counts_per_rev,
    PROFILE.gear_ratio,
    PROFILE.current_limit,
    PROTOCOL_VERSION,
    PROFILE.watchdog_ms,
)

# Real time is the subject: a scripted firmware thread behind a real socket, on the wall clock.
pytestmark = pytest.mark.realtime

Step = tuple[Message, Sequence[Message]]


class ScriptedFirmware:
    def __init__(self, steps: Sequence[Step]) -> None:
        self.steps = list(steps)
        self.used = 0
        self.mismatch: str | None = None
        self.server = socket.socket()
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.url = f"socket://127.0.0.1:{self.server.getsockname()[1]}"
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        connection, _ = self.server.accept()
        decoder = FrameDecoder()
        with connection:
            connection.settimeout(2.0)
            while self.used < len(self.steps):
                try:
                    data = connection.recv(4096)
                except TimeoutError:
                    return
                if not data:
                    return
                for message in decoder.feed(data):
                    expected, replies = self.steps[self.used]
                    if message != expected:
                        self.mismatch = f"step {self.used}: expected {expected}, got {message}"
                        return
                    self.used += 1
                    for reply in replies:
                        connection.sendall(encode(reply))
            time.sleep(0.2)  # keep the link up while the host reads the last replies

    def assert_complete(self) -> None:
        self.thread.join(timeout=3.0)
        assert self.mismatch is None, self.mismatch
        assert self.used == len(self.steps), f"only {self.used}/{len(self.steps)} steps used"


@contextmanager
def firmware(steps: Sequence[Step]) -> Iterator[ScriptedFirmware]:
    scripted = ScriptedFirmware(steps)
    try:
        yield scripted
    finally:
        scripted.server.close()


def test_handshake_then_command_and_sample_transcript() -> None:
    sample = SampleMessage(1, 1000, PROFILE.angle_to_counts(0.5), 0.1, 0x11, 0, 1)
    steps: list[Step] = [
        (HelloRequest(PROTOCOL_VERSION, PROFILE.watchdog_ms), [HELLO]),
        (CommandMessage(1, 0.25, int(CommandFlag.ENABLE), 0), [sample]),
        (CommandMessage(2, 0.0, int(CommandFlag.ESTOP), 1), []),
        (CommandMessage(0, 0.0, 0, 0), []),  # close() always ends with a safe command
    ]
    with firmware(steps) as scripted:
        device = SerialDevice(scripted.url, PROFILE)
        info = device.open()
        assert info.counts_per_rev == PROFILE.counts_per_rev
        device.write_command(Command(1, 0.25, enable=True, estop=False))
        wait_for(lambda: device.read_sample() is not None, timeout_s=2.0)
        got = device.read_sample()
        assert got is not None and got.joint_angle == pytest.approx(0.5, abs=1e-4)
        device.write_command(Command(2, 0.3, enable=False, estop=True, sample_seq=1))
        device.close()
        scripted.assert_complete()


def test_a_nan_setpoint_never_leaves_the_host_enabled() -> None:
    steps: list[Step] = [
        (HelloRequest(PROTOCOL_VERSION, PROFILE.watchdog_ms), [HELLO]),
        (CommandMessage(5, 0.0, 0, 0), []),
        (CommandMessage(0, 0.0, 0, 0), []),
    ]
    with firmware(steps) as scripted:
        device = SerialDevice(scripted.url, PROFILE)
        device.open()
        device.write_command(Command(5, float("nan"), enable=True, estop=False))
        device.close()
        scripted.assert_complete()


def test_profile_mismatch_is_refused_after_the_handshake() -> None:
    other = HELLO._replace(gear_ratio=43.0)
    steps: list[Step] = [
        (HelloRequest(PROTOCOL_VERSION, PROFILE.watchdog_ms), [other]),
        (CommandMessage(0, 0.0, 0, 0), []),
    ]
    with firmware(steps) as scripted:
        with pytest.raises(ProfileError, match=r"gear_ratio: profile 86\.0, device 43\.0"):
            SerialDevice(scripted.url, PROFILE).open()
        scripted.assert_complete()


def test_reader_reopens_the_transport_after_the_link_drops() -> None:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(2)
    url = f"socket://127.0.0.1:{server.getsockname()[1]}"
    sample = SampleMessage(9, 5000, 0, 0.0, 0, 0, 0)

    def serve() -> None:
        first, _ = server.accept()
        with first:
            first.settimeout(2.0)
            first.recv(4096)  # the hello request
            first.sendall(encode(HELLO))
            time.sleep(0.05)
        # The link dropped; the host reconnects and gets samples again.
        second, _ = server.accept()
        with second:
            for _ in range(50):
                try:
                    second.sendall(encode(sample))
                except OSError:
                    return  # the host got what it needed and closed
                time.sleep(0.005)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    device = SerialDevice(url, PROFILE)
    try:
        device.open()
        wait_for(lambda: device.read_sample() is not None, timeout_s=3.0)
        got = device.read_sample()
        assert got is not None and got.seq == 9
        assert device.reconnects == 1 and device.read_errors >= 1
    finally:
        device.close()
        thread.join(timeout=3.0)
        server.close()
