import time

import pytest

from backend.hardware.device import Command, DeviceFault
from backend.hardware.profile import load_profile
from backend.hardware.simulated import SimulatedDevice


def test_sim_runs_in_real_time_and_the_hand_moves_the_knee() -> None:
    device = SimulatedDevice()
    info = device.open()
    try:
        assert info.device_id == device.profile.device_id
        first = device.read_sample()
        wall_start = time.monotonic()
        time.sleep(0.2)
        later = device.read_sample()
        wall_us = (time.monotonic() - wall_start) * 1e6
        assert first is not None and later is not None
        elapsed_us = later.device_time_us - first.device_time_us
        # Device time follows the wall clock (a host stall is skipped, not replayed): within
        # the 20 ms catch-up cap plus one sample period either side.
        assert wall_us - 45_000 <= elapsed_us <= wall_us + 5_000
        assert later.joint_angle != pytest.approx(first.joint_angle, abs=1e-4)
        assert later.current == 0.0  # nothing enabled: zero current at start-up
    finally:
        device.close()


def test_sim_applies_commands_and_its_watchdog_latches() -> None:
    device = SimulatedDevice(load_profile().with_updates(watchdog_ms=100))
    device.open()
    try:
        for seq in range(1, 40):
            device.write_command(Command(seq, 0.3, enable=True, estop=False))
            time.sleep(0.001)
        sample = device.read_sample()
        assert sample is not None and sample.current == pytest.approx(0.3, rel=0.05)
        time.sleep(0.3)  # no commands for 3 × the watchdog time
        sample = device.read_sample()
        assert sample is not None and sample.faults & DeviceFault.WATCHDOG
        assert device.core.applied_current == 0.0
    finally:
        device.close()


def test_sim_read_before_open_returns_nothing() -> None:
    assert SimulatedDevice().read_sample() is None
