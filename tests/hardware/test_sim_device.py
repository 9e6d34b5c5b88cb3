"""The in-process simulated device on a virtual clock: its physics follows the clock it is
given, and its firmware's watchdog trips at the profile's real 20 ms."""

import math

import pytest

from backend.clock import VirtualClock
from backend.hardware.device import Command, DeviceError, DeviceFault, LinkCounters
from backend.hardware.native_knee import NativeKnee
from backend.hardware.profile import load_profile
from backend.hardware.profiled_knee import build_firmware
from backend.hardware.protocol import HelloRequest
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


def test_queued_commands_give_the_samples_of_commands_applied_when_written() -> None:
    """write_command queues the command at its device time; the next read applies it there and
    reads, in one library call (the loop's case), or command by command when several wait or a
    catch-up is due. The samples equal those of the same firmware and knee (its plant in
    Python) given each command as it was written: across 1–7 ms periods, a stall past the
    catch-up cap, reads without a command, two commands between reads, an e-stop and its
    clear, and a set-point beyond a float32 (sent by the conversion of the slow path)."""
    clock = VirtualClock()
    device = SimulatedDevice(clock=clock)
    device.open()
    reference = build_firmware(device.profile, native=False)
    reference.handle_hello_request(HelloRequest(0, device.profile.watchdog_ms), 0)
    start_ns = clock.monotonic_ns()

    def now_us() -> int:
        return (clock.monotonic_ns() - start_ns) // 1000

    def caught_up() -> int:
        us = now_us()
        if us - reference.time_us > MAX_CATCH_UP_US:
            reference.jump_to(us - MAX_CATCH_UP_US)
        return us

    def write(seq: int, current: float, flags: int) -> None:
        enable, estop, clear = (bool(flags & f) for f in (1, 2, 4))
        device.write_command(Command(seq, current, enable, estop, clear))
        reference.command_at(seq, current, flags, 0, caught_up())

    seen: list[tuple[object, ...]] = []
    for seq in range(1, 3000):
        clock.advance(0.007 if seq % 89 == 0 else 0.06 if seq == 1500 else 0.001)
        sample = device.read_sample()
        expected = reference.sample_at(caught_up())
        assert sample is not None
        got = (sample.seq, sample.device_time_us, sample.encoder_count, sample.current,
               sample.status, sample.faults, sample.last_command_seq)  # fmt: skip
        assert got == tuple(expected), seq
        seen.append(got)
        if seq % 53 == 0:
            continue  # a read without a command
        flags = 1 if 100 < seq < 2500 else 0
        flags |= 2 if 1800 <= seq < 1810 else 4 if 1810 <= seq < 1815 else 0
        current = 1e39 if seq == 700 else 0.9 * math.sin(seq / 40.0)
        write(seq, current, flags)
        if seq % 31 == 0:
            write(seq, -current, flags)  # a second command before the next read
    device.close()
    assert len({s[2] for s in seen}) > 100  # the knee moved
    assert any(s[5] & DeviceFault.ESTOP for s in seen)  # the e-stop latched
    assert not seen[-1][5] & DeviceFault.ESTOP  # and was cleared


def test_the_sample_angle_is_the_profile_s_conversion_of_its_count_to_the_bit() -> None:
    """read_sample converts the count as DeviceProfile.counts_to_angle does (written out), for
    another encoder direction, gear ratio and joint zero too."""
    for profile in (
        load_profile(),
        load_profile().with_updates(encoder_sign=-1, gear_ratio=51.0, joint_zero=0.37),
    ):
        clock = VirtualClock()
        device = SimulatedDevice(profile, clock=clock)
        device.open()
        try:
            angles = []
            for seq in range(1, 400):
                clock.advance(0.001)
                sample = device.read_sample()
                assert sample is not None
                expected = profile.counts_to_angle(sample.encoder_count)
                assert sample.joint_angle.hex() == expected.hex()
                angles.append(sample.joint_angle)
                device.write_command(Command(seq, 0.3, enable=True, estop=False))
        finally:
            device.close()
        assert len(set(angles)) > 50  # the knee moved through many counts
