"""The controller over the real serial path: SerialDevice ↔ pty ↔ firmware emulator."""

import time

import numpy as np
import pytest

from backend.control import Controller, ControlSettings
from backend.hardware.device import DeviceFault
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.firmware_pty import FaultInjection
from backend.model.params import PAPER_BEST
from tests.control.devices import TOLERANT_STALE_MS, relaxed_profile
from tests.utils.waiting import wait_for


@pytest.mark.realtime
def test_crepitus_trial_over_the_pty_produces_stick_slip_at_the_model_torques() -> None:
    device = EmulatedSerialDevice(relaxed_profile())
    controller = Controller(device, ControlSettings(stale_sample_ms=TOLERANT_STALE_MS))
    controller.start()
    try:
        assert controller.status().device_kind == "emulator"
        controller.start_trial(PAPER_BEST, "pty-trial")
        time.sleep(1.0)
        recording = controller.end_trial()
        assert controller.status().faults == ()
    finally:
        controller.stop()
    # The emulator's firmware offers device rendering, so the C core rendered the trial.
    assert recording.renderer == "device"
    assert recording.render_rate_hz == device.info.render_rate_hz > 1000
    columns = recording.columns
    phase = columns["phase"]
    torque = columns["torque"]
    # Both phases, several switches: the hand moves the knee through stick-slip cycles.
    assert set(np.unique(phase)) == {0, 1}
    assert np.count_nonzero(np.diff(phase.astype(int)) != 0) >= 4
    # Sticking torque builds up to T_smax; slipping presents ±T_k (float32 on the device).
    t_smax, t_k = PAPER_BEST.max_static_torque, PAPER_BEST.kinetic_torque
    assert np.max(np.abs(torque)) == pytest.approx(t_smax, rel=0.05)
    assert np.max(np.abs(torque)) <= t_smax * (1 + 1e-6)
    rendering = np.arange(len(torque)) >= np.flatnonzero(torque)[0]
    np.testing.assert_allclose(np.abs(torque[(phase == 0) & rendering]), t_k, rtol=1e-6)
    # The host only sends heartbeats: no current set-point, the device's torque recorded.
    np.testing.assert_array_equal(columns["command"], 0.0)
    np.testing.assert_array_equal(columns["torque_commanded"], torque)
    assert recording.quality["saturated_ticks"] == 0.0
    # The heartbeats reached the emulator over the serial path.
    assert device.emulator is None or device.emulator.stats.commands_received > 300


@pytest.mark.realtime
def test_controller_stopping_lets_the_emulator_watchdog_zero_the_current() -> None:
    device = EmulatedSerialDevice(relaxed_profile(watchdog_ms=20))
    controller = Controller(device, ControlSettings(stale_sample_ms=TOLERANT_STALE_MS))
    controller.start()
    try:
        controller.start_trial(PAPER_BEST, "t")
        emulator = device.emulator
        assert emulator is not None
        assert wait_for(lambda: emulator.core.enabled)
        # Simulate a hung host: the loop thread stops sending without a final zero command.
        original = device.write_command
        device.write_command = lambda command: None  # type: ignore[method-assign]
        assert wait_for(lambda: emulator.core.faults & DeviceFault.WATCHDOG != 0, 1.0)
        assert emulator.core.applied_current == 0.0
        device.write_command = original  # type: ignore[method-assign]
        assert wait_for(lambda: any("watchdog" in f for f in controller.status().faults))
    finally:
        controller.stop()


@pytest.mark.realtime
def test_a_corrupting_link_shows_in_the_trials_quality_and_flags_it_degraded() -> None:
    # 1 % of the bytes corrupted both ways: about a third of the samples are lost. Rendered
    # on the host, so that every lost sample is a tick without a new measurement.
    device = EmulatedSerialDevice(
        relaxed_profile(), injection=FaultInjection(corrupt_rate=0.01, seed=3)
    )
    settings = ControlSettings(stale_sample_ms=TOLERANT_STALE_MS, renderer="host")
    controller = Controller(device, settings)
    controller.start()
    try:
        controller.start_trial(PAPER_BEST, "noisy")
        time.sleep(1.0)
        recording = controller.end_trial()
        status = controller.status()
    finally:
        controller.stop()
    assert recording.renderer == "host"
    quality = recording.quality
    assert quality["bad_frames"] > 10 and quality["crc_errors"] > 0
    assert quality["new_sample_fraction"] < 0.9 and quality["degraded"] == 1.0
    assert quality["longest_gap_ms"] >= 2.0
    assert status.link_bad_frames >= quality["bad_frames"]
    assert status.last_trial_quality == quality
