"""The cross-built ELF boots in QEMU (netduinoplus2, an STM32F405) and speaks to SerialDevice."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import serial

from backend.cli.emulate import qemu_command
from backend.hardware.device import Command, DeviceFault, Sample, StatusFlag
from backend.hardware.profile import load_profile
from backend.hardware.serial_device import SerialDevice
from backend.model.params import PAPER_BEST


@pytest.fixture
def qemu_pty(firmware_build: Path) -> Iterator[str]:
    process = subprocess.Popen(
        qemu_command(firmware_build / "qemu" / "crepitus.elf"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        match = re.search(r"(/dev/pts/\d+)", line)
        assert match, f"qemu did not print a pty: {line!r}"
        path = match.group(1)
        # QEMU polls a pty for a connected reader about once a second and drops bytes while it
        # sees none, so one handle stays open (and unread) for the whole test. Wait until the
        # firmware streams through it (QEMU prints the pty before the CPU runs).
        with serial.Serial(path, timeout=0.1) as keeper:
            deadline = time.monotonic() + 10.0
            while not keeper.read(64) and time.monotonic() < deadline:
                pass
            yield path
    finally:
        if process.stdout is not None:
            process.stdout.close()
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)


def wait_for(device: SerialDevice, condition: Callable[[Sample], bool]) -> Sample:
    """The first sample meeting ``condition`` within 5 s of wall time (QEMU may run slower
    than real time on a loaded host; the device's own clock is what its watchdog counts)."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        sample = device.read_sample()
        if sample is not None and condition(sample):
            return sample
        time.sleep(0.005)
    raise AssertionError(f"no such sample within 5 s; last {device.read_sample()}")


def test_the_elf_handshakes_streams_latches_estop_and_watchdog(qemu_pty: str) -> None:
    device = SerialDevice(qemu_pty, load_profile())
    info = device.open()
    try:
        assert info.device_id == "re35-dummy"
        assert device.renders_on_device and device.render_rate_hz == 2000
        device.upload_render_params(PAPER_BEST)
        device.start_render()
        first = wait_for(device, lambda s: bool(s.status & StatusFlag.RENDERING))
        # 2 s of device time (QEMU without KVM may run slower than real time on a busy host).
        deadline = time.monotonic() + 60.0
        seq = 0
        sample = first
        phases = set()
        stuck: list[tuple[float, float]] = []  # (T, θ) of stuck samples
        while sample.device_time_us - first.device_time_us < 2_000_000:
            assert time.monotonic() < deadline, "QEMU did not run 2 s of device time in 60 s"
            seq += 1
            device.write_command(Command(seq, 0.0, enable=True, estop=False))  # heartbeat
            time.sleep(0.002)
            sample = device.read_sample() or sample
            phases.add(sample.phase)
            if sample.phase == 1 and sample.torque is not None and sample.theta is not None:
                stuck.append((sample.torque, sample.theta))
        assert sample.seq - first.seq >= 1900  # 1 kHz of samples on the device's clock
        # (A rare corrupted frame on a loaded host's pty is counted, not asserted away: main's
        # emulator test sees the same; the resynchronisation is checked below.)
        assert device.stats.frames >= 1900
        assert sample.status & StatusFlag.RENDERING and sample.faults == 0
        assert phases >= {0, 1} and sample.slip_events > 0  # the device rendered stick-slip
        assert sample.torque is not None and abs(sample.torque) <= 0.8 + 1e-6
        # θ comes with the samples: stuck, T is the spring's k_r·θ within ±T_smax (eq. 1).
        assert len(stuck) > 20 and any(theta != 0.0 for _, theta in stuck)
        for torque, theta in stuck:
            limit = PAPER_BEST.max_static_torque
            spring = max(-limit, min(limit, PAPER_BEST.rotary_stiffness * theta))
            assert torque == pytest.approx(spring, rel=1e-5, abs=1e-6)
        # Heartbeats stop: the device watchdog zeroes the output and latches.
        sample = wait_for(device, lambda s: bool(s.faults & DeviceFault.WATCHDOG))
        assert sample.current == 0.0 and not sample.status & StatusFlag.ENABLED
        assert not sample.status & StatusFlag.RENDERING
        # Clear, then e-stop: it latches until cleared, whatever the commands ask.
        for _ in range(5):
            seq += 1
            device.write_command(Command(seq, 0.0, enable=False, estop=False, clear_faults=True))
            time.sleep(0.005)
        seq += 1
        device.write_command(Command(seq, 0.0, enable=False, estop=True))
        for _ in range(40):
            seq += 1
            device.write_command(Command(seq, 0.3, enable=True, estop=False))
            time.sleep(0.005)
        sample = wait_for(device, lambda s: s.last_command_seq == seq)
        assert sample.faults & DeviceFault.ESTOP and not sample.status & StatusFlag.ENABLED
        assert sample.current == 0.0
        # Corrupted bytes on the wire are counted and dropped, and the stream resynchronises.
        bad_before = device.stats.bad_frames
        device._write(b"\x05\x01\x99\x42\x17")  # a frame with a broken CRC
        device._write(b"\x00")
        received = device.samples_received
        deadline = time.monotonic() + 5.0  # QEMU may run slower than real time on a busy host
        while device.samples_received < received + 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert device.samples_received >= received + 50
        assert device.stats.bad_frames == bad_before  # the device, not the host, dropped it
    finally:
        device.close()


def test_crepitus_emulate_qemu_prints_a_pty_the_lab_can_open(firmware_build: Path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "emulate", "--qemu", "--duration", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        path = process.stdout.readline().strip()
        assert path.startswith("/dev/pts/"), path
        device = SerialDevice(path, load_profile())
        info = device.open()
        try:
            assert info.protocol_version == 2 and device.renders_on_device
            assert wait_for(device, lambda s: s.seq > 0).encoder_count != 0
        finally:
            device.close()
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=10)
        if process.stdout is not None:
            process.stdout.close()
        if process.stderr is not None:
            process.stderr.close()
    assert process.returncode == 0
