"""Host-stall immunity through the controller (issue 11): a trial rendered on the device over
the emulator survives a 150 ms stall of the host's control loop; the same stall cuts a
host-rendered trial; a stall longer than the device's render watchdog zeroes the output and
latches a fault on the device that the controller reports.

The subject is real time (the real pty, the emulator's real-time firmware, the loop's thread),
so these tests run on the real clock. The profile and the control settings are the shipped
ones: 15 ms stale limit and 20 ms watchdog under host rendering, 250 ms render watchdog.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from backend.control import Controller, ControlSettings
from backend.control.telemetry import TrialRecording
from backend.hardware.device import DeviceFault, StatusFlag
from backend.hardware.profile import load_profile
from backend.model.params import PAPER_BEST
from tests.control.devices import StallingEmulatedDevice
from tests.utils.waiting import wait_for

pytestmark = pytest.mark.realtime

PROFILE = load_profile()
STALL_S = 0.150


#: Host rendering's limits in the contrast test [ms]: looser than the shipped 15 ms stale limit
#: and 20 ms watchdog, so that this loaded test machine's own stalls of a few tens of ms (see
#: docs/control.md, "Trials cut by stale_samples under load") do not cut the trial before the
#: injected stall does; the 150 ms stall is three times over them.
HOST_LIMIT_MS = 50


class StalledTrial:
    """A controller (own thread) on a :class:`StallingEmulatedDevice`: the shipped profile and
    settings for device rendering (``"auto"``), :data:`HOST_LIMIT_MS` for ``"host"``."""

    def __init__(self, renderer: str) -> None:
        if renderer == "host":
            profile = PROFILE.with_updates(watchdog_ms=HOST_LIMIT_MS)
            settings = ControlSettings(renderer="host", stale_sample_ms=HOST_LIMIT_MS)
        else:
            profile, settings = PROFILE, ControlSettings()
        self.device = StallingEmulatedDevice(profile)
        self.controller = Controller(self.device, settings)
        self.cuts: list[tuple[float, str]] = []
        self.controller.add_fault_listener(lambda r: self.cuts.append((time.monotonic(), r)))

    def run(self, stall_s: float, before_s: float = 0.4, after_s: float = 0.4) -> TrialRecording:
        """A trial: ``before_s`` of rendering, one loop stall of ``stall_s``, ``after_s``."""
        self.device.stall_started = self.device.stall_ended = 0.0
        self.cuts.clear()
        self.controller.start_trial(PAPER_BEST, "stalled")
        time.sleep(before_s)
        self.device.stall_once(stall_s)
        assert wait_for(lambda: self.device.stall_ended > 0.0, stall_s + 1.0)
        time.sleep(after_s)
        return self.controller.end_trial()


@pytest.fixture
def stalled(request: pytest.FixtureRequest) -> Iterator[StalledTrial]:
    trial = StalledTrial(request.param)
    trial.controller.start()
    try:
        yield trial
    finally:
        trial.controller.stop()


@pytest.mark.parametrize("stalled", ["auto"], indirect=True)
def test_a_150_ms_host_stall_neither_drops_the_device_torque_nor_cuts_the_trial(
    stalled: StalledTrial,
) -> None:
    device, controller = stalled.device, stalled.controller
    recording = stalled.run(STALL_S)
    status = controller.status()
    assert recording.renderer == "device" and status.renderer == "device"
    # Not cut: no fault anywhere, the host's 15 ms stale limit did not apply while the device
    # rendered (the loop saw a 150 ms old sample after the stall).
    assert stalled.cuts == [] and status.faults == ()
    assert device.stall_ended - device.stall_started >= STALL_S
    # The recording lacks host ticks during the stall (the loop was asleep) ...
    t = recording.columns["t"]
    assert np.max(np.diff(t)) >= STALL_S - 0.01
    # ... but the device went on sampling and rendering straight through it: every sample it
    # sent while no command reached it shows the renderer on, the output enabled, no fault,
    # the torque it presented, and no gap in its own clock.
    during = device.longest_silence()
    assert len(during) >= 140  # 1 kHz for the 150 ms stall
    assert all(s.status & StatusFlag.RENDERING and s.status & StatusFlag.ENABLED for s in during)
    assert all(s.faults == 0 and s.torque is not None for s in during)
    device_us = np.array([s.device_time_us for s in during])
    assert np.max(np.diff(device_us)) < 20_000  # far below the stall: no gap on the device
    torques = np.array([s.torque for s in during], dtype=float)
    assert np.max(np.abs(torques)) > 0.1 * PAPER_BEST.max_static_torque
    assert np.count_nonzero(torques) == len(torques)  # never dropped to zero
    assert during[-1].slip_events >= during[0].slip_events
    # After the stall the recording goes on with the device's torque.
    after = recording.columns["torque"][t > t[np.argmax(np.diff(t))]]
    assert len(after) > 100 and np.count_nonzero(after) == len(after)


@pytest.mark.parametrize("stalled", ["host"], indirect=True)
def test_the_same_stall_cuts_a_host_rendered_trial_and_zeroes_the_current(
    stalled: StalledTrial,
) -> None:
    device, controller = stalled.device, stalled.controller
    # This loaded machine's own stalls cut host-rendered trials now and then (that is the
    # point of device rendering); the subject here is a trial still running when the injected
    # stall comes, so a trial cut before it is run again.
    for _ in range(4):
        recording = stalled.run(STALL_S)
        if stalled.cuts and stalled.cuts[0][0] >= device.stall_started:
            break
        controller.clear_faults()
    assert recording.renderer == "host" and controller.status().renderer == "host"
    # The reference: no command for 150 ms trips the device watchdog, and the sample the loop
    # finds after the stall is over the stale limit. Either cuts the trial.
    assert len(stalled.cuts) == 1
    cut_at, reason = stalled.cuts[0]
    assert cut_at >= device.stall_started
    assert reason.startswith(("stale_samples", "device_fault: watchdog"))
    silence = device.longest_silence()  # the device's samples while no command came
    trip = next(s for s in silence if s.faults & DeviceFault.WATCHDOG)
    assert trip.device_time_us - silence[0].device_time_us <= (HOST_LIMIT_MS + 2) * 1000
    later = [s for s in silence if s.device_time_us >= trip.device_time_us + 10_000]
    assert later and all(s.faults & DeviceFault.WATCHDOG for s in later)
    assert all(abs(s.current) < 1e-3 for s in later)  # the motor current decayed to zero [A]
    assert device.emulator is not None and device.emulator.core.applied_current == 0.0


@pytest.mark.parametrize("stalled", ["auto"], indirect=True)
def test_a_stall_longer_than_the_render_watchdog_zeroes_the_output_and_latches_a_fault(
    stalled: StalledTrial,
) -> None:
    device, controller = stalled.device, stalled.controller
    watchdog_s = PROFILE.render_watchdog_ms / 1000.0
    recording = stalled.run(watchdog_s + 0.15)
    assert recording.renderer == "device"
    # On the device, in its own time from the last command it got: rendering on until its
    # render watchdog ran out, then output off, current zero, WATCHDOG latched.
    silence = device.longest_silence()
    trip = next(s for s in silence if s.faults & DeviceFault.WATCHDOG)
    waited_us = trip.device_time_us - silence[0].device_time_us
    assert PROFILE.render_watchdog_ms * 1000 - 1000 <= waited_us <= (watchdog_s + 0.002) * 1e6
    early = [s for s in silence if s.device_time_us < trip.device_time_us]
    late = [s for s in silence if s.device_time_us >= trip.device_time_us + 10_000]
    assert len(early) >= 240
    assert all(s.status & StatusFlag.RENDERING and s.faults == 0 for s in early)
    assert late and all(s.faults & DeviceFault.WATCHDOG for s in late)
    assert all(not s.status & (StatusFlag.RENDERING | StatusFlag.ENABLED) for s in late)
    assert all(abs(s.current) < 1e-3 and s.torque is None for s in late)
    start = device.stall_started
    # The controller reports it and the trial was cut.
    faults = controller.status().faults
    assert any(f.startswith("device_fault: watchdog") for f in faults)
    assert len(stalled.cuts) == 1 and stalled.cuts[0][0] >= start + watchdog_s
    assert device.emulator is not None and device.emulator.core.applied_current == 0.0
