"""Protocol 2 end to end: SerialDevice ↔ pty ↔ the C firmware rendering the model itself."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from backend.control import Controller, ControllerStatus, ControlSettings
from backend.hardware.device import Command, DeviceFault, Sample, StatusFlag
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.firmware_pty import FirmwareEmulator
from backend.hardware.profile import ProfileError, dump_profile, load_profile, parse_profile
from backend.hardware.profiled_knee import build_plant
from backend.hardware.serial_device import DeviceError, SerialDevice
from backend.model.params import PAPER_BEST, StickSlipParams

PROFILE = load_profile()


def wait_for(
    device: SerialDevice, condition: Callable[[Sample], bool], timeout_s: float = 2.0
) -> Sample:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sample = device.read_sample()
        if sample is not None and condition(sample):
            return sample
        time.sleep(0.001)
    raise AssertionError(f"no such sample within {timeout_s} s; last {device.read_sample()}")


def wait_for_status(
    controller: Controller, condition: Callable[[ControllerStatus], bool], timeout_s: float = 3.0
) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition(controller.status()):
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def device() -> Iterator[EmulatedSerialDevice]:
    dev = EmulatedSerialDevice(PROFILE)
    dev.open()
    yield dev
    dev.close()


class Heartbeat:
    def __init__(self, device: SerialDevice) -> None:
        self.device = device
        self.seq = 0

    def run(self, duration_s: float, enable: bool = True) -> list[Sample]:
        samples = []
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.seq += 1
            self.device.write_command(Command(self.seq, 0.0, enable=enable, estop=False))
            sample = self.device.read_sample()
            if sample is not None:
                samples.append(sample)
            time.sleep(0.001)
        return samples


def test_handshake_offers_device_rendering_at_10_khz(device: EmulatedSerialDevice) -> None:
    assert device.renders_on_device
    assert device.render_rate_hz == 10_000
    assert device.info is not None and device.info.protocol_version == 2


def test_the_device_renders_the_trial_and_reports_torque_phase_and_slips(
    device: EmulatedSerialDevice,
) -> None:
    device.upload_render_params(PAPER_BEST)
    device.start_render()
    beat = Heartbeat(device)
    samples = beat.run(1.5)
    rendering = [s for s in samples if s.status & StatusFlag.RENDERING]
    assert len(rendering) > 200
    torques = [s.torque for s in rendering if s.torque is not None]
    assert max(abs(t) for t in torques) <= PAPER_BEST.max_static_torque + 1e-6
    assert {s.phase for s in rendering} == {0, 1}  # stick and slip both rendered
    assert rendering[-1].slip_events > 0
    assert any(s.current != 0.0 for s in rendering)
    # θ comes with every rendered sample: while stuck the torque is the spring's k_r·θ (eq. 1),
    # while slipping ±T_k with θ swinging on (eqs. 7–8), not held at its break value.
    assert all(s.theta is not None for s in rendering)
    stuck = [s for s in rendering if s.phase == 1 and s.torque is not None and s.theta]
    assert len(stuck) > 50
    for s in stuck:
        assert s.theta is not None and s.torque is not None
        spring = PAPER_BEST.rotary_stiffness * s.theta
        expected = max(-PAPER_BEST.max_static_torque, min(PAPER_BEST.max_static_torque, spring))
        assert s.torque == pytest.approx(expected, rel=1e-5, abs=1e-6)
    slipping = {s.theta for s in rendering if s.phase == 0}
    assert len(slipping) > 10
    device.stop_render()
    sample = wait_for(device, lambda s: not s.status & StatusFlag.RENDERING)
    assert sample.faults == 0 and sample.theta is None
    assert wait_for(device, lambda s: abs(s.current) < 1e-3).torque is None


@pytest.mark.realtime
def test_a_device_rendered_trial_records_the_devices_theta() -> None:
    device = EmulatedSerialDevice(PROFILE)
    controller = Controller(device, ControlSettings())
    controller.start()
    try:
        assert wait_for_status(controller, lambda status: status.connected)
        controller.start_trial(PAPER_BEST, "theta")
        time.sleep(0.8)
        recording = controller.end_trial()
    finally:
        controller.stop()
    assert recording.renderer == "device"
    theta, torque, phase = (recording.columns[name] for name in ("theta", "torque", "phase"))
    rendered = torque != 0.0
    assert np.count_nonzero(rendered) > 300 and set(phase[rendered]) == {0, 1}
    # The recorded θ is the device's: eq. 1 holds row by row while stuck (not θ = 0).
    stuck = rendered & (phase == 1)
    spring = np.clip(
        PAPER_BEST.rotary_stiffness * theta[stuck],
        -PAPER_BEST.max_static_torque,
        PAPER_BEST.max_static_torque,
    )
    np.testing.assert_allclose(torque[stuck], spring, rtol=1e-5, atol=1e-6)
    assert np.count_nonzero(theta[rendered & (phase == 0)]) > 10


def test_a_refused_parameter_is_named_in_words(device: EmulatedSerialDevice) -> None:
    # k_r = 5000 N·m/rad breaks 2·b/T = 2 · 0.1 · 10 kHz = 2000 N·m/rad.
    stiff = StickSlipParams(0.0025, 5000.0, 0.1, 0.8)
    with pytest.raises(DeviceError, match=r"k_r \(rotary_stiffness\) = 5000 N·m/rad.*passivity"):
        device.upload_render_params(stiff)
    too_strong = StickSlipParams(0.0025, 100.0, 0.1, 2.9)
    with pytest.raises(DeviceError, match=r"T_smax \(max_static_torque\) = 2.9 N·m.*deliver"):
        device.upload_render_params(too_strong)
    with pytest.raises(DeviceError, match="no parameters uploaded"):
        device.start_render()


def test_a_150_ms_host_stall_leaves_the_torque_running_and_a_longer_one_latches(
    device: EmulatedSerialDevice,
) -> None:
    device.upload_render_params(PAPER_BEST)
    device.start_render()
    beat = Heartbeat(device)
    beat.run(0.3)
    before = device.read_sample()
    assert before is not None and before.status & StatusFlag.RENDERING
    time.sleep(0.15)  # the host's loop stalls: no heartbeats
    after = beat.run(0.2)
    assert all(s.faults == 0 for s in after)
    assert all(s.status & StatusFlag.RENDERING for s in after)
    # No gap: the device sampled (and rendered) straight through the host's stall.
    seqs = [s.seq for s in after]
    assert seqs[0] - before.seq >= 100
    # Longer than the device watchdog (250 ms): output off, WATCHDOG latched.
    time.sleep(0.4)
    sample = wait_for(device, lambda s: bool(s.faults & DeviceFault.WATCHDOG))
    assert not sample.status & StatusFlag.ENABLED and not sample.status & StatusFlag.RENDERING
    assert device.emulator is not None
    assert device.emulator.core.applied_current == 0.0


def test_old_firmware_keeps_working_with_host_rendering() -> None:
    board = FirmwareBoard(
        build_plant(PROFILE, substep_s=1e-4),
        device_id=PROFILE.device_id,
        counts_per_rev=PROFILE.counts_per_rev,
        gear_ratio=PROFILE.gear_ratio,
        current_limit=PROFILE.current_limit,
        max_protocol=1,
    )
    with FirmwareEmulator(board) as emulator:
        device = SerialDevice(emulator.path, PROFILE)
        info = device.open()
        try:
            assert info.protocol_version == 1 and not device.renders_on_device
            with pytest.raises(DeviceError, match="does not render"):
                device.upload_render_params(PAPER_BEST)
            beat = Heartbeat(device)
            for _ in range(3):
                beat.seq += 1
                device.write_command(Command(beat.seq, 0.2, enable=True, estop=False))
                time.sleep(0.005)
            sample = wait_for(device, lambda s: bool(s.status & StatusFlag.ENABLED))
            assert sample.torque is None and sample.phase is None
        finally:
            device.close()


def test_the_render_watchdog_is_a_bounded_profile_setting_the_device_uses() -> None:
    assert PROFILE.render_watchdog_ms == 250
    shorter = PROFILE.with_updates(render_watchdog_ms=120)
    assert parse_profile(dump_profile(shorter)) == shorter
    assert SerialDevice("loop://", shorter).render_params(PAPER_BEST).render_watchdog_ms == 120
    # Optional in [device]: an older profile file without it gets the 250 ms default.
    text = dump_profile(PROFILE).replace("render_watchdog_ms = 250\n", "")
    assert "render_watchdog_ms" not in text
    assert parse_profile(text).render_watchdog_ms == 250
    for bad in (0, 1001):
        with pytest.raises(ProfileError, match=r"render_watchdog_ms = .*between 1 and 1000 ms"):
            PROFILE.with_updates(render_watchdog_ms=bad)
    with pytest.raises(ProfileError, match=r"\[device\] render_watchdog_ms must be an integer"):
        parse_profile(
            dump_profile(PROFILE).replace("render_watchdog_ms = 250", "render_watchdog_ms = 2.5")
        )
