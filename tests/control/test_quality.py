"""Per-trial link quality and the torque actually commanded after saturation (virtual time)."""

import numpy as np
import pytest

from backend.clock import VirtualClock
from backend.control import QUALITY_KEYS, ControlFlag, Controller, ControlSettings
from backend.hardware.device import LinkCounters, Sample
from backend.model.params import PAPER_BEST, StickSlipParams
from tests.control.devices import TamperedDevice


def stepped(device: TamperedDevice, settings: ControlSettings | None = None) -> Controller:
    controller = Controller(device, settings or ControlSettings(), clock=device.clock)
    controller.start(thread=False)
    return controller


def test_a_lossy_link_is_measured_and_flags_the_trial_degraded() -> None:
    device = TamperedDevice(VirtualClock())
    controller = stepped(device)
    ticks = 0

    def lose_every_fourth(sample: Sample) -> Sample:
        nonlocal ticks
        ticks += 1
        return sample if ticks % 4 else sample._replace(seq=sample.seq - 1)  # no new sample

    try:
        controller.run_for(0.01)
        device.link = LinkCounters(bad_frames=3, crc_errors=1)  # before the trial
        device.tamper = lose_every_fourth
        controller.start_trial(PAPER_BEST, "lossy")
        controller.run_for(1.0)
        device.link = LinkCounters(bad_frames=253, crc_errors=101)
        recording = controller.end_trial()
        status = controller.status()
    finally:
        controller.stop()
    quality = recording.quality
    assert tuple(quality) == QUALITY_KEYS
    assert quality["ticks"] == 1000.0
    assert quality["new_sample_fraction"] == pytest.approx(0.75, abs=0.002)
    assert quality["longest_gap_ms"] == pytest.approx(2.0)
    assert quality["bad_frames"] == 250.0 and quality["crc_errors"] == 100.0
    assert quality["degraded"] == 1.0  # below the profile's 0.9
    new = recording.columns["flags"] & ControlFlag.NEW_SAMPLE
    assert np.count_nonzero(new) == quality["new_sample_fraction"] * quality["ticks"]
    assert status.last_trial_quality == quality
    assert (status.link_bad_frames, status.link_crc_errors) == (253, 101)


def test_a_clean_trial_is_not_degraded_and_status_shows_it() -> None:
    device = TamperedDevice(VirtualClock())
    controller = stepped(device)
    try:
        assert controller.status().last_trial_quality is None
        controller.start_trial(PAPER_BEST, "clean")
        controller.run_for(0.5)
        quality = controller.end_trial().quality
    finally:
        controller.stop()
    assert quality["new_sample_fraction"] == 1.0 and quality["degraded"] == 0.0
    assert quality["bad_frames"] == 0.0 and quality["saturated_ticks"] == 0.0


def test_saturated_ticks_record_the_torque_actually_commanded() -> None:
    device = TamperedDevice(VirtualClock())
    # 1.0 N·m of joint torque at most; the parameters ask for up to 2.5 N·m.
    controller = stepped(device, ControlSettings(torque_limit=1.0))
    strong = StickSlipParams(
        inertia=0.0025, rotary_stiffness=80.0, kinetic_torque=0.3, max_static_torque=2.5
    )
    try:
        controller.start_trial(strong, "strong")
        controller.run_for(2.0)
        recording = controller.end_trial()
    finally:
        controller.stop()
    columns = recording.columns
    saturated = (columns["flags"] & ControlFlag.SATURATED) != 0
    assert recording.quality["saturated_ticks"] == np.count_nonzero(saturated) > 50
    torque, commanded = columns["torque"], columns["torque_commanded"]
    # Where saturated, the wearer got less than the model asked for, in the same direction;
    # elsewhere exactly the model's torque.
    assert np.all(np.abs(commanded[saturated]) < np.abs(torque[saturated]))
    assert np.all(np.sign(commanded[saturated]) == np.sign(torque[saturated]))
    np.testing.assert_allclose(commanded[~saturated], torque[~saturated], atol=1e-12)
    assert np.max(np.abs(torque)) > 2.0
    # The commanded torque never exceeds the limit plus the friction compensation.
    profile = device.profile
    compensation = profile.gear_friction * profile.compensation_gain
    assert np.max(np.abs(commanded)) <= 1.0 + compensation + 1e-9
