"""The in-process simulated device on a virtual clock: its physics follows the clock it is
given, and its firmware's watchdog trips at the profile's real 20 ms."""

import pytest

from backend.clock import VirtualClock
from backend.hardware.device import Command, DeviceError, DeviceFault, LinkCounters
from backend.hardware.native_knee import NativeKnee
from backend.hardware.profile import load_profile
from backend.hardware.sim_device import MAX_CATCH_UP_US, SimulatedDevice


def test_device_time_follows_its_clock_and_the_hand_moves_the_knee() -> None:
    clock = VirtualClock()
    device = SimulatedDevice(clock=clock)
    info = device.open()
    try:
        assert info.device_id == device.profile.device_id
        first = device.read_sample()
        clock.advance(0.2)
        later = device.read_sample()
        assert first is not None and later is not None
        assert later.device_time_us - first.device_time_us == 200_000
        assert later.host_time - first.host_time == pytest.approx(0.2, abs=1e-9)
        assert later.joint_angle != pytest.approx(first.joint_angle, abs=1e-4)
        assert later.current == 0.0  # nothing enabled: zero current at start-up
    finally:
        device.close()


def test_a_host_stall_is_skipped_not_replayed() -> None:
    clock = VirtualClock()
    device = SimulatedDevice(clock=clock)
    device.open()
    try:
        device.read_sample()
        before_us = device.core.time_us
        plant = device.core.plant
        assert isinstance(plant, NativeKnee)  # the lab's default plant runs in C
        physics_before = plant.time
        clock.advance(1.0)
        after = device.read_sample()
        assert after is not None and after.device_time_us == before_us + 1_000_000
        # The device clock jumped the stall; the physics ran only its last MAX_CATCH_UP_US.
        ran = plant.time - physics_before
        assert ran == pytest.approx((MAX_CATCH_UP_US + 250) * 1e-6)  # + one substep
    finally:
        device.close()


def test_commands_apply_and_the_watchdog_trips_at_the_real_20_ms() -> None:
    clock = VirtualClock()
    device = SimulatedDevice(load_profile(), clock=clock)
    assert device.profile.watchdog_ms == 20
    device.open()
    try:
        for seq in range(1, 40):
            device.write_command(Command(seq, 0.3, enable=True, estop=False))
            clock.advance(0.001)
        sample = device.read_sample()
        assert sample is not None and sample.current == pytest.approx(0.3, rel=0.05)
        clock.advance(0.019)  # 20 ms since the last command: still within the watchdog
        sample = device.read_sample()
        assert sample is not None and sample.faults == 0
        clock.advance(0.0015)
        sample = device.read_sample()
        assert sample is not None and sample.faults & DeviceFault.WATCHDOG
        assert device.core.applied_current == 0.0
    finally:
        device.close()


def test_the_same_commands_give_the_same_samples_to_the_bit() -> None:
    def run() -> list[tuple[int, float, float]]:
        clock = VirtualClock()
        device = SimulatedDevice(clock=clock)
        device.open()
        out = []
        for seq in range(1, 500):
            device.write_command(Command(seq, 0.2 * (seq % 7 - 3), enable=True, estop=False))
            clock.advance(0.001)
            sample = device.read_sample()
            assert sample is not None
            out.append((sample.encoder_count, sample.current, sample.joint_angle))
        device.close()
        return out

    assert run() == run()


def test_the_sim_names_what_the_controller_needs_and_renders_on_the_host() -> None:
    device = SimulatedDevice()
    assert not device.streams_samples and not device.renders_on_device
    assert device.link_counters() == LinkCounters(0, 0)
    with pytest.raises(DeviceError, match="render on the host"):
        device.start_render()


def test_sim_read_before_open_returns_nothing() -> None:
    assert SimulatedDevice().read_sample() is None
