"""The serial path end to end: SerialDevice ↔ real pseudo-terminal ↔ firmware emulator."""

import time
from collections.abc import Callable, Iterator

import pytest

from backend.hardware.device import Command, DeviceFault, StatusFlag
from backend.hardware.emulator import FaultInjection, FirmwareEmulator
from backend.hardware.knee_sim import build_firmware
from backend.hardware.profile import DeviceProfile, load_profile
from backend.hardware.protocol import PROTOCOL_VERSION
from backend.hardware.serial_device import DeviceError, SerialDevice


def wait_for(condition: Callable[[], bool], timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.001)
    return condition()


class Link:
    def __init__(self, profile: DeviceProfile, injection: FaultInjection | None = None) -> None:
        self.profile = profile
        self.emulator = FirmwareEmulator(build_firmware(profile), injection=injection)
        self.path = self.emulator.start()
        self.device = SerialDevice(self.path, profile)
        self.seq = 0

    def send(
        self, current: float, enable: bool = True, estop: bool = False, clear_faults: bool = False
    ) -> None:
        self.seq += 1
        self.device.write_command(Command(self.seq, current, enable, estop, clear_faults))

    def heartbeat(self, duration_s: float, current: float = 0.0, enable: bool = True) -> None:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.send(current, enable)
            time.sleep(0.001)


@pytest.fixture
def link() -> Iterator[Link]:
    pair = Link(load_profile())
    pair.device.open()
    yield pair
    pair.device.close()
    pair.emulator.stop()


def test_handshake_reports_the_profile_constants(link: Link) -> None:
    info = link.device.info
    assert info is not None
    assert info.device_id == link.profile.device_id
    assert info.counts_per_rev == link.profile.counts_per_rev
    assert info.gear_ratio == pytest.approx(link.profile.gear_ratio)
    assert info.protocol_version == PROTOCOL_VERSION
    assert info.watchdog_ms == link.profile.watchdog_ms
    assert link.path.startswith("/dev/")


def test_handshake_mismatch_with_the_profile_names_the_field() -> None:
    emulated = load_profile()
    pair = Link(emulated)
    try:
        host_view = emulated.with_updates(counts_per_rev=4096)
        with pytest.raises(Exception, match="counts_per_rev: profile 4096, device 2000"):
            SerialDevice(pair.path, host_view).open()
    finally:
        pair.emulator.stop()


def test_no_firmware_means_a_clear_handshake_error() -> None:
    emulator = FirmwareEmulator(build_firmware(load_profile()))
    emulator.stall(5.0)
    path = emulator.start()
    try:
        with pytest.raises(DeviceError, match="no handshake reply"):
            SerialDevice(path, load_profile()).open()
    finally:
        emulator.stop()


def test_sustained_streaming_keeps_up_without_errors(link: Link) -> None:
    seqs = []
    link_start = link.device.samples_received
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        sample = link.device.read_sample()
        if sample is not None:
            seqs.append(sample.seq)
        link.send(0.0, enable=False)
        time.sleep(0.001)
    received = link.device.samples_received - link_start
    assert received > 250  # 500 expected at 1 kHz; generous for a loaded machine
    assert seqs == sorted(seqs)
    assert link.device.stats.bad_frames == 0


def test_watchdog_zeroes_the_current_within_the_watchdog_time(link: Link) -> None:
    core = link.emulator.core
    link.heartbeat(0.1, current=0.3)
    assert core.applied_current == pytest.approx(0.3)
    stopped = time.monotonic()
    assert wait_for(lambda: core.faults & DeviceFault.WATCHDOG != 0, 1.0)
    # Device time: zero exactly within the watchdog (+ one physics substep).
    report = link.device.fault_reports
    assert wait_for(lambda: len(report) > 0, 1.0)
    assert report[-1].time_us - core.last_command_us <= core.watchdog_ms * 1000 + 250
    assert core.applied_current == 0.0
    # Wall time: generous bound for a loaded machine.
    assert time.monotonic() - stopped < 0.5
    sample = link.device.read_sample()
    assert wait_for(lambda: (s := link.device.read_sample()) is not None and s.current == 0.0)
    assert sample is not None
    assert wait_for(
        lambda: (
            (s := link.device.read_sample()) is not None and s.faults & DeviceFault.WATCHDOG != 0
        )
    )
    # Latched: enable commands alone do not bring the current back.
    link.heartbeat(0.03, current=0.3)
    assert core.applied_current == 0.0


def test_estop_reaches_the_device_quickly_and_stays_latched(link: Link) -> None:
    core = link.emulator.core
    link.heartbeat(0.05, current=0.3)
    sent = time.monotonic()
    link.send(0.3, enable=True, estop=True)
    assert wait_for(lambda: core.faults & DeviceFault.ESTOP != 0, 1.0)
    latency = time.monotonic() - sent
    assert core.applied_current == 0.0
    assert latency < 0.1
    assert wait_for(
        lambda: (s := link.device.read_sample()) is not None and s.status & StatusFlag.ESTOPPED != 0
    )
    link.heartbeat(0.03, current=0.3)
    assert core.applied_current == 0.0
    link.send(0.0, enable=False, clear_faults=True)
    link.heartbeat(0.03, current=0.3)
    assert core.applied_current == pytest.approx(0.3)


def test_corrupted_and_dropped_bytes_are_counted_without_desynchronising(link: Link) -> None:
    link.emulator.set_rates(drop_rate=0.003, corrupt_rate=0.003)
    link.heartbeat(0.5, enable=False)
    stats = link.device.stats
    assert stats.bad_frames > 0
    assert link.emulator.stats.bytes_dropped + link.emulator.stats.bytes_corrupted > 0
    assert stats.frames > 0.6 * link.emulator.stats.samples_sent
    link.emulator.set_rates(0.0, 0.0)
    time.sleep(0.02)
    bad_before, frames_before = stats.bad_frames, stats.frames
    link.heartbeat(0.2, enable=False)
    assert stats.frames - frames_before > 100
    assert stats.bad_frames - bad_before <= 1  # at most the frame cut by the switch


def test_disconnect_then_reconnect_and_re_enable(link: Link) -> None:
    core = link.emulator.core
    link.heartbeat(0.05, current=0.2)
    link.emulator.disconnect(0.15)
    before = link.device.samples_received
    link.heartbeat(0.1, current=0.2)
    assert link.device.samples_received - before < 5
    assert core.faults & DeviceFault.WATCHDOG
    assert core.applied_current == 0.0
    time.sleep(0.1)
    # The link is back: handshake again, clear, enable.
    link.device.handshake()
    link.send(0.0, enable=False, clear_faults=True)
    link.heartbeat(0.05, current=0.2)
    assert core.faults == 0
    assert core.applied_current == pytest.approx(0.2)


def test_host_closes_and_reopens_the_same_pty(link: Link) -> None:
    link.device.close()
    again = SerialDevice(link.path, link.profile)
    try:
        assert again.open().device_id == link.profile.device_id
        assert wait_for(lambda: again.read_sample() is not None)
    finally:
        again.close()
