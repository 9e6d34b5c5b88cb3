"""Calibration sweeps on the simulated dummy with a known friction and zero, in virtual time
(the sweep is one more update on the controller's loop, stepped on a virtual clock); the CLI
over the firmware emulator's pty on the real clock."""

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from backend.cli import main
from backend.clock import VirtualClock
from backend.control.calibration import CalibrationError, SweepPlan, calibrate
from backend.hardware.device import Sample
from backend.hardware.profile import (
    DEFAULT_PROFILE_PATH,
    DeviceProfile,
    dump_profile,
    load_profile,
)
from backend.hardware.profiled_knee import KneeTruth
from backend.hardware.sim_device import SimulatedDevice
from tests.control.devices import relaxed_profile

#: The shipped stale limit (100 ms) and watchdog (20 ms): virtual time has no stalls.
PLAN = SweepPlan(speed=0.5, low=-0.3, high=0.9)


def test_sweeps_recover_the_known_friction_and_zero() -> None:
    truth = KneeTruth(gear_friction=0.31, joint_zero=0.06, link_free=True)
    with _simulated(truth) as (profile, device):
        result = calibrate(device, profile, PLAN, device.clock)
    assert result.gear_friction == pytest.approx(0.31, abs=0.03)
    assert result.joint_zero == pytest.approx(0.06, abs=0.015)
    assert result.gravity_torque == pytest.approx(truth.link_gravity, rel=0.1)
    updated = result.updated(profile)
    assert updated.gear_friction == pytest.approx(result.gear_friction, abs=1e-4)
    assert updated.watchdog_ms == profile.watchdog_ms


@contextmanager
def _simulated(
    truth: KneeTruth,
    device_class: type[SimulatedDevice] = SimulatedDevice,
    profile: DeviceProfile | None = None,
) -> Iterator[tuple[DeviceProfile, SimulatedDevice]]:
    """An opened simulated dummy on a virtual clock with a known truth, and its profile."""
    profile = profile if profile is not None else load_profile()
    device = device_class(profile, truth=truth, clock=VirtualClock())
    device.open()
    try:
        yield profile, device
    finally:
        device.close()


class _StallingDevice(SimulatedDevice):
    """The host loop freezes for 0.6 s once, mid-sweep, as a badly loaded lab PC may (the
    device's watchdog is set long enough to ride it out: the subject is the sweep's clock)."""

    reads = 0

    def read_sample(self) -> Sample | None:
        self.reads += 1
        if self.reads == 1500:
            assert isinstance(self.clock, VirtualClock)
            self.clock.advance(0.6)
        return super().read_sample()


def test_a_host_stall_pauses_the_sweep_instead_of_jerking_the_link() -> None:
    truth = KneeTruth(gear_friction=0.31, joint_zero=0.06, link_free=True)
    with _simulated(truth, _StallingDevice, relaxed_profile()) as (profile, device):
        result = calibrate(device, profile, PLAN, device.clock)
    assert isinstance(device, _StallingDevice) and device.reads > 1500
    assert result.gear_friction == pytest.approx(0.31, abs=0.03)
    assert result.joint_zero == pytest.approx(0.06, abs=0.015)


def test_a_host_stall_on_a_link_without_gravity_stays_under_the_velocity_limit() -> None:
    truth = KneeTruth(gear_friction=0.2, link_free=True, link_gravity=0.0)
    with _simulated(truth, _StallingDevice, relaxed_profile()) as (profile, device):
        with pytest.raises(CalibrationError, match="joint zero cannot be found"):
            calibrate(device, profile, PLAN, device.clock)
        assert isinstance(device, _StallingDevice) and device.reads > 1500


def test_a_link_without_gravity_cannot_give_a_zero() -> None:
    truth = KneeTruth(gear_friction=0.2, link_free=True, link_gravity=0.0)
    with _simulated(truth) as (profile, device), pytest.raises(
        CalibrationError, match="joint zero cannot be found"
    ):
        calibrate(device, profile, PLAN, device.clock)


def test_a_stalled_device_stops_the_sweep_at_the_stale_limit() -> None:
    class Frozen(SimulatedDevice):
        reads = 0
        last: Sample | None = None

        def read_sample(self) -> Sample | None:
            self.reads += 1
            if self.reads > 1000 and self.last is not None:
                return self.last  # the same sample again: it ages on the loop's clock
            self.last = super().read_sample()
            return self.last

    truth = KneeTruth(gear_friction=0.31, joint_zero=0.06, link_free=True)
    with _simulated(truth, Frozen) as (profile, device):
        with pytest.raises(CalibrationError, match=r"sweep stopped: stale_samples: .* 101 ms old"):
            calibrate(device, profile, PLAN, device.clock)
        assert device.core.applied_current == 0.0 or not device.core.enabled


def test_sweep_outside_the_profile_range_is_refused() -> None:
    profile = load_profile()
    with pytest.raises(CalibrationError, match="must lie inside the profile range"):
        calibrate(SimulatedDevice(profile), profile, SweepPlan(low=-1.0, high=0.5))


@pytest.mark.realtime
def test_cli_writes_an_updated_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = tmp_path / "dummy.toml"
    source.write_text(dump_profile(relaxed_profile()))
    out = tmp_path / "dummy_new.toml"
    code = main(
        [
            "calibrate",
            "--device",
            "emulator",
            "--profile",
            str(source),
            "--out",
            str(out),
            "--stale-ms",
            "2000",  # a loaded CI machine can stall for a few hundred ms
            "--speed",
            "0.5",
            "--low",
            "-0.3",
            "--high",
            "0.9",
            "--emulator-gear-friction",
            "0.24",
            "--emulator-joint-zero",
            "-0.03",
        ]
    )
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    written = load_profile(out)
    assert written.gear_friction == pytest.approx(0.24, abs=0.03)
    assert written.joint_zero == pytest.approx(-0.03, abs=0.015)
    assert printed["gear_friction"] == written.gear_friction
    assert out.read_text().startswith("# Calibrated by `crepitus calibrate")


def test_cli_bad_device_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["calibrate", "--device", "usb", "--profile", str(DEFAULT_PROFILE_PATH)])
    assert code == 2
    assert "device must be sim, emulator or serial:PORT" in capsys.readouterr().err
