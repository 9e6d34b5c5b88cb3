"""The serial path end to end: SerialDevice ↔ real pseudo-terminal ↔ firmware emulator."""

import time
from collections.abc import Iterator

import pytest

from backend.hardware.device import Command, DeviceFault, StatusFlag
from backend.hardware.firmware_pty import EMULATOR_TICK_US, FaultInjection, FirmwareEmulator
from backend.hardware.profile import DeviceProfile, load_profile
from backend.hardware.profiled_knee import build_firmware
from backend.hardware.protocol import PROTOCOL_VERSION
from backend.hardware.serial_device import DeviceError, SerialDevice
from tests.utils.waiting import wait_for

# Real time is the subject: the serial path over a real pty to the emulated firmware.
pytestmark = pytest.mark.realtime


class Link:
    def __init__(self, profile: DeviceProfile, injection: FaultInjection | None = None) -> None:
        self.profile = profile
        self.emulator = FirmwareEmulator(
            build_firmware(profile, substep_us=EMULATOR_TICK_US), injection=injection
        )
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
    emulator = FirmwareEmulator(build_firmware(load_profile(), substep_us=EMULATOR_TICK_US))
    emulator.stall(5.0, watchdog=False)  # a board whose firmware is not running
    path = emulator.start()
    try:
        with pytest.raises(DeviceError, match="no handshake reply"):
            SerialDevice(path, load_profile()).open()
    finally:
        emulator.stop()


def test_sustained_streaming_keeps_up_without_errors(link: Link) -> None:
    seqs = []
    time.sleep(0.05)
    received_start = link.device.samples_received
    sent_start = link.emulator.stats.samples_sent
    end = time.monotonic() + 0.8
    while time.monotonic() < end:
        sample = link.device.read_sample()
        if sample is not None:
            seqs.append(sample.seq)
        link.send(0.0, enable=False)
        time.sleep(0.001)
    sent = link.emulator.stats.samples_sent - sent_start
    assert sent > 300  # 800 at 1 kHz; generous for a loaded machine
    # Every sample arrives (the reader may lag on a loaded machine, but loses nothing).
    assert wait_for(lambda: link.device.samples_received - received_start >= sent - 5)
    assert seqs == sorted(seqs)
    # No errors, except a frame the emulator could only write in part because the host had
    # not drained the pty yet (counted on its side).
    assert link.device.stats.bad_frames <= link.emulator.stats.output_overflows


def test_watchdog_zeroes_the_current_within_the_watchdog_time(link: Link) -> None:
    core = link.emulator.core
    # Establish a current (retrying if a stall of this loaded machine tripped the watchdog).
    for _ in range(20):
        link.send(0.0, enable=False, clear_faults=True)
        link.heartbeat(0.05, current=0.3)
        if core.applied_current == pytest.approx(0.3):
            break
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
    # One frame over the pty: about a millisecond (benchmarks/loop.py measures it); the bound
    # only allows for a loaded CI machine's occasional 100+ ms stall.
    assert latency < 0.5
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
    link.heartbeat(0.2, enable=False)  # mangled frames still in the pty drain meanwhile
    bad_before, frames_before = stats.bad_frames, stats.frames
    sent_before = link.emulator.stats.samples_sent
    link.heartbeat(0.3, enable=False)
    time.sleep(0.05)
    sent = link.emulator.stats.samples_sent - sent_before
    assert sent > 100
    assert stats.frames - frames_before >= sent - 60  # back in sync: every frame decodes
    assert stats.bad_frames - bad_before <= 1 + link.emulator.stats.output_overflows


def test_disconnect_then_reconnect_and_re_enable(link: Link) -> None:
    core = link.emulator.core
    link.heartbeat(0.05, current=0.2)
    link.emulator.disconnect(0.15)
    before = link.device.samples_received
    link.heartbeat(0.1, current=0.2)
    assert link.device.samples_received - before < 50  # only frames already in flight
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


def test_writes_never_block_when_the_firmware_stops_reading(link: Link) -> None:
    # A firmware that hangs for good (no IWDG to end it) reads nothing: the pty fills up.
    link.emulator.stall(2.0, watchdog=False)
    start = time.monotonic()
    slowest = 0.0
    for _ in range(3000):
        before = time.monotonic()
        link.send(0.0, enable=False)
        slowest = max(slowest, time.monotonic() - before)
    assert link.device.write_overflows > 0
    # Generous for a loaded machine; a blocking write would wait for the whole 2 s stall.
    assert slowest < 0.5
    assert time.monotonic() - start < 1.5
    # When the firmware reads again, the stream resynchronises.
    time.sleep(max(0.0, 2.1 - (time.monotonic() - start)))
    bad_before = link.emulator.decoder.stats.bad_frames
    link.heartbeat(0.1, enable=False)
    received = link.emulator.stats.commands_received

    def thirty_more() -> bool:
        link.heartbeat(0.01, enable=False)
        return link.emulator.stats.commands_received >= received + 30

    assert wait_for(thirty_more, timeout_s=2.0, poll_s=0.0)
    assert link.emulator.decoder.stats.bad_frames - bad_before <= 2


def test_emulate_cli_prints_the_pty_path_and_a_summary(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from backend.cli import main

    assert main(["emulate", "--duration", "0.3", "--drop-rate", "0.01"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip().startswith("/dev/")
    summary = captured.err.strip().splitlines()[-1]
    assert '"samples_sent"' in summary and '"bytes_dropped"' in summary


def test_emulate_cli_rejects_a_bad_rate(capsys: pytest.CaptureFixture[str]) -> None:
    from backend.cli import main

    assert main(["emulate", "--corrupt-rate", "1.5"]) == 2
    assert "corrupt_rate must be between 0 and 1" in capsys.readouterr().err
