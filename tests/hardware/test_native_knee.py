"""The knee stepped in C (``backend/hardware/native_knee.py``) is the Python plant to the bit:
the same encoder counts, currents, angles and hand torques for the same set-points, in either
device direction; the board's C heartbeat (``HostCore.command``) is the frame the Python encoder
sends; and the plants the C knee does not cover stay in Python."""

from __future__ import annotations

import math
import random

import pytest

from backend.hardware.device import Command, DeviceFault
from backend.hardware.firmware_core import HostCore, make_config
from backend.hardware.native_knee import NativeKnee, supports
from backend.hardware.profile import load_profile
from backend.hardware.profiled_knee import KneeTruth, ProfiledKnee, build_firmware, build_plant
from backend.hardware.protocol import CommandFlag, CommandMessage, encode
from backend.model.drive import ConstantVelocity, Sinusoid, VirtualHand
from backend.model.knee import KneeConfig, KneePlant

PROFILE = load_profile()
TICK_S = 0.00025

DRIVES = {
    "default hand": (None, None),
    "hand at constant velocity": (
        VirtualHand(reference=ConstantVelocity(velocity=0.4, start_angle=0.2), max_torque=3.0),
        None,
    ),
    "stiff fast hand": (
        VirtualHand(reference=Sinusoid(1.0, 2.0, 0.5), stiffness=40.0, damping=0.0), None,
    ),
    "free link under gravity": (None, KneeTruth(link_free=True, link_gravity=0.9)),
    "off-profile truth": (None, KneeTruth(gear_friction=0.35, joint_zero=0.1)),
}


def _setpoints(n: int, seed: int) -> list[float]:
    """Set-points [A] across and beyond the limit, with NaNs (the amplifier disables)."""
    rng = random.Random(seed)
    out = [rng.uniform(-4.0, 4.0) if rng.random() < 0.95 else math.nan for _ in range(n)]
    return [math.nan if x != x else float(x) for x in out]


@pytest.mark.parametrize("name", list(DRIVES))
@pytest.mark.parametrize("signs", [(1, 1), (-1, -1), (1, -1)])
def test_the_c_knee_steps_as_the_python_plant_to_the_bit(
    name: str, signs: tuple[int, int]
) -> None:
    drive, truth = DRIVES[name]
    profile = PROFILE.with_updates(encoder_sign=signs[0], motor_sign=signs[1])
    python = build_plant(profile, drive, truth, TICK_S, native=False)
    native = build_plant(profile, drive, truth, TICK_S)
    assert isinstance(python, ProfiledKnee) and isinstance(native, NativeKnee)
    counts_seen = set()
    for current in _setpoints(8000, seed=len(name)):  # 2 s of ticks
        python.step(current, TICK_S)
        native.step(current, TICK_S)
        assert native.encoder_count == python.encoder_count
        assert native.motor_current == python.motor_current
        counts_seen.add(native.encoder_count)
    plant = python.plant
    assert (native.time, native.link_angle, native.link_velocity, native.hand_torque) == (
        plant.time, plant.link_angle, plant.link_velocity, plant.hand_torque,
    )  # fmt: skip
    assert len(counts_seen) > 100  # the knee really moved


def test_a_board_with_the_c_knee_reports_the_samples_of_the_python_plant() -> None:
    boards = [build_firmware(PROFILE, native=native) for native in (False, True)]
    assert isinstance(boards[1].plant, NativeKnee) and isinstance(boards[0].plant, ProfiledKnee)
    samples: list[list[object]] = [[], []]
    for board, out in zip(boards, samples, strict=True):
        now_us = 0
        for seq in range(1, 1500):
            now_us += 1000 if seq % 97 else 7000  # a host stall now and then
            board.advance(now_us)
            out.append(board.sample())
            current = 0.8 * math.sin(seq / 50.0)
            flags = int(CommandFlag.ENABLE) if 200 < seq < 1200 else 0
            board.handle_command(CommandMessage(seq, current, flags, 0), now_us)
    assert samples[0] == samples[1]
    assert len({s.encoder_count for s in samples[1]}) > 100  # type: ignore[attr-defined]


def test_the_one_call_read_and_command_give_the_samples_of_the_python_plant() -> None:
    """The simulated device's path (``sample_at``: ticks and the reading in one library call;
    ``command_at``: no drain per command) equals advance → sample → handle_command on the
    Python plant, across stalls and several drains of the UART buffer (the read's own: only one
    stall, while the output is off, is longer than a run of ticks between drains); and the
    fault report the core sent is still there to take."""
    python, native = build_firmware(PROFILE, native=False), build_firmware(PROFILE)
    assert isinstance(native.plant, NativeKnee)
    samples: list[list[object]] = [[], []]
    now_us = 0
    for seq in range(1, 6000):  # 6 s: the core streams far more than the drain threshold
        now_us += 1000 if seq % 97 else (7000 if seq % 2 else 22_000)
        now_us += 60_000 if seq == 150 else 0  # longer than a run of ticks between drains
        python.advance(now_us)
        samples[0].append(python.sample())
        samples[1].append(native.sample_at(now_us))
        current = 0.8 * math.sin(seq / 50.0)
        # enabled only after 2 s of streaming: an undrained UART would have dropped the report
        flags = int(CommandFlag.ENABLE) if 2000 < seq < 5000 else 0
        python.handle_command(CommandMessage(seq, current, flags, 0), now_us)
        native.command_at(seq, current, flags, 0, now_us)
    assert samples[0] == samples[1]
    assert len({s.encoder_count for s in samples[1]}) > 100  # type: ignore[attr-defined]
    # a 22 ms stall while enabled tripped the 20 ms watchdog (latched: one report)
    reports = [board.take_fault_reports() for board in (python, native)]
    assert reports[0] == reports[1]
    assert reports[1] and all(r.faults & DeviceFault.WATCHDOG for r in reports[1])


def test_the_c_heartbeat_is_the_frame_the_python_encoder_sends() -> None:
    config = make_config(
        device_id="X", counts_per_rev=2000, gear_ratio=86.0, current_limit=3.0,
        watchdog_ms=20, tick_hz=4000, max_protocol=2,
    )  # fmt: skip
    by_frame, by_call = HostCore(config), HostCore(config)
    flags = [CommandFlag.ENABLE, CommandFlag.NONE, CommandFlag.ENABLE | CommandFlag.ESTOP,
             CommandFlag.CLEAR_FAULTS, CommandFlag.ENABLE]  # fmt: skip
    for seq, flag in enumerate(flags * 20, start=1):
        message = CommandMessage(seq, 0.37 * (seq % 7 - 3), int(flag), seq // 2)
        by_frame.receive(encode(message))
        by_frame.poll()
        applied = by_call.command(*message)
        assert applied == by_frame.applied_current
        for core in (by_frame, by_call):
            core.step(1000 + seq, 0.1, False)
        a, b = by_frame.status(), by_call.status()
        fields = ("commands_received", "last_command_seq", "faults", "enabled", "status")
        assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields], seq
        assert by_frame.transmit() == by_call.transmit()
    assert by_call.status().commands_received == 100


def test_the_plants_the_c_knee_does_not_cover_stay_in_python() -> None:
    cuffed = KneePlant(KneeConfig(cuff_stiffness=80.0), VirtualHand())
    prescribed = KneePlant(KneeConfig(), Sinusoid())
    other_reference = KneePlant(KneeConfig(), VirtualHand(reference=_Ramp()))
    for plant in (cuffed, prescribed, other_reference):
        assert not supports(plant)
        with pytest.raises(ValueError, match="native knee covers rigid cuffs"):
            NativeKnee(plant, PROFILE, 0.0, TICK_S)
    assert isinstance(build_plant(PROFILE, Sinusoid(), None, TICK_S), ProfiledKnee)
    native = build_plant(PROFILE, None, None, TICK_S)
    assert isinstance(native, NativeKnee)
    with pytest.raises(ValueError, match=r"steps its tick of 0\.00025 s"):
        native.step(0.0, 0.001)


def test_the_simulated_device_runs_the_c_knee() -> None:
    from backend.clock import VirtualClock
    from backend.hardware.sim_device import SimulatedDevice

    clock = VirtualClock()
    device = SimulatedDevice(clock=clock)
    device.open()
    try:
        assert isinstance(device.core.plant, NativeKnee)
        first = device.read_sample()
        clock.advance(0.5)
        device.write_command(Command(1, 0.0, enable=True, estop=False))
        later = device.read_sample()
        assert first is not None and later is not None
        assert later.encoder_count != first.encoder_count  # the default hand moves the leg
    finally:
        device.close()


class _Ramp:
    def kinematics(self, t: float) -> tuple[float, float, float]:
        return 0.1 * t, 0.1, 0.0


def test_the_one_call_command_and_read_counts_the_ticks_as_the_two_calls_do() -> None:
    """command_read_at (cr_sim_step: the ticks counted and the clock moved in C) against
    command_at then read_at on a twin board: the same samples, clock and sequence, for
    commands written before the board's clock (no ticks), reads within the same tick, and
    runs past the longest one call does (then it does nothing and says so)."""
    fast, twin = build_firmware(PROFILE), build_firmware(PROFILE)
    rng = random.Random(4)
    now_us = 0
    refused = 0
    for seq in range(1, 3000):
        command_us = now_us - rng.choice([0, 0, 130, 400, 2000])  # written a while ago
        now_us += rng.choice([0, 90, 250, 1000, 1000, 1000, 1730, 7000, 30_000])
        flags = int(CommandFlag.ENABLE) if 200 < seq < 2600 else 0
        command = ((seq, 0.7 * math.sin(seq / 30.0), flags, 0), command_us)
        fields = fast.command_read_at(command, now_us)
        if fields is None:  # the two-call path instead, as the simulated device takes it
            refused += 1
            fast.command_at(*command[0], max(command_us, fast.time_us))
            fields = fast.read_at(now_us)
        twin.command_at(*command[0], max(command_us, twin.time_us))
        assert fields == twin.read_at(now_us), seq
        assert (fast.time_us, fast._sample_seq) == (twin.time_us, twin._sample_seq)
    assert 0 < refused < 600  # some runs were too long for one call
