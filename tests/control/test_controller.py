"""The controller's safety behaviour against the simulated knee, stepped in virtual time.

Every test here runs the loop synchronously on a :class:`VirtualClock` with the shipped
defaults (15 ms stale-sample limit, the profile's 20 ms device watchdog): no sleeping, no
tolerance for machine stalls, and the same result every run.
"""

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from backend.clock import VirtualClock
from backend.control import ControlFlag, Controller, ControllerError, ControlSettings, LiveSample
from backend.hardware.device import DeviceFault, Sample
from backend.model.params import PAPER_BEST, StickSlipParams
from backend.model.trace import TRACE_DTYPES
from tests.control.devices import TamperedDevice

SETTINGS = ControlSettings()


@pytest.fixture
def clock() -> VirtualClock:
    return VirtualClock()


@pytest.fixture
def device(clock: VirtualClock) -> TamperedDevice:
    return TamperedDevice(clock)


def stepped(device: TamperedDevice, settings: ControlSettings = SETTINGS) -> Controller:
    controller = Controller(device, settings, clock=device.clock)
    controller.start(thread=False)
    return controller


@pytest.fixture
def controller(device: TamperedDevice) -> Iterator[Controller]:
    c = stepped(device)
    yield c
    c.stop()


def last_enabled(device: TamperedDevice) -> bool:
    log = device.commands()
    return bool(log) and log[-1][1].enable


def test_shipped_defaults_are_the_real_limits(device: TamperedDevice) -> None:
    assert SETTINGS.stale_sample_ms == 15.0
    assert device.profile.watchdog_ms == 20


def test_startup_is_torque_free_until_a_trial_starts(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.run_for(0.05)
    log = device.commands()
    assert len(log) == 50
    assert all(not c.enable and c.current_setpoint == 0.0 for _, c in log)
    status = controller.status()
    assert status.running and status.connected and not status.torque_enabled
    assert status.trial_key is None and status.faults == () and not status.estopped


def test_trial_renders_torque_and_end_trial_zeroes_it(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.3)
    status = controller.status()
    assert status.trial_key == "t1" and status.torque_enabled
    recording = controller.end_trial()
    mark = len(device.commands())
    assert recording.trial_key == "t1" and not recording.truncated
    assert tuple(recording.columns) == tuple(TRACE_DTYPES)
    assert recording.columns["phase"].dtype == np.int8
    assert recording.columns["flags"].dtype == np.uint32
    assert len(recording) == 300
    assert recording.renderer == "host" and recording.render_rate_hz == 1000.0
    assert np.any(recording.columns["command"] != 0.0)
    assert np.all(np.diff(recording.columns["t"]) > 0)
    controller.run_for(0.01)
    tail = device.commands()[mark:]
    assert len(tail) == 10 and all(not c.enable and c.current_setpoint == 0.0 for _, c in tail)
    assert not controller.status().torque_enabled


def test_estop_latches_until_cleared_and_cuts_the_trial(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.05)
    assert last_enabled(device)
    controller.estop()
    controller.step()
    assert reasons == ["e-stop"]
    mark = len(device.commands())
    controller.run_for(0.05)
    tail = device.commands()[mark - 1 :]
    assert len(tail) == 51
    assert all(c.estop and not c.enable and c.current_setpoint == 0.0 for _, c in tail)
    assert device.core.faults & DeviceFault.ESTOP
    assert controller.status().estopped
    with pytest.raises(ControllerError, match="e-stop is latched"):
        controller.start_trial(PAPER_BEST, "t2")
    recording = controller.end_trial()  # the cut trial's data is still collected
    assert recording.columns["flags"][-1] & ControlFlag.ESTOPPED
    controller.clear_estop()
    controller.run_for(0.01)
    assert device.core.faults == 0
    controller.start_trial(PAPER_BEST, "t3")
    controller.run_for(0.01)
    assert last_enabled(device)
    controller.end_trial()


def test_stale_samples_fault_at_the_shipped_15_ms(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.02)
    assert last_enabled(device)
    device.freeze = True  # the same sample again and again: host_time no longer advances
    controller.run_for(0.015)  # the frozen sample is now exactly 15 ms old: not yet stale
    assert controller.status().faults == () and last_enabled(device)
    controller.step()  # 16 ms
    faults = controller.status().faults
    assert faults == ("stale_samples: latest sample 16 ms old (limit 15 ms)",)
    assert reasons == [faults[0]]
    assert not last_enabled(device)
    device.freeze = False
    controller.end_trial()
    controller.clear_faults()
    controller.step()
    assert controller.status().faults == ()


def test_stale_samples_between_trials_show_but_do_not_latch(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.run_for(0.01)
    device.freeze = True  # no fresh sample while no trial runs
    controller.run_for(0.05)
    assert not controller.status().connected
    assert controller.status().faults == ()
    assert not last_enabled(device)
    device.freeze = False
    controller.step()
    assert controller.status().connected
    controller.start_trial(PAPER_BEST, "after-gap")  # no clearing needed
    controller.step()
    assert last_enabled(device)
    controller.end_trial()


def test_a_hung_host_is_caught_by_the_device_watchdog_at_the_shipped_20_ms(
    controller: Controller, device: TamperedDevice, clock: VirtualClock
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.05)
    assert device.core.enabled
    clock.advance(0.019)  # the loop stalls 19 ms (20 ms since its last command): still fine
    controller.step()
    assert device.core.faults == 0 and controller.status().faults == ()
    clock.advance(0.0205)  # now 20.5 ms without a command: the device's watchdog trips
    controller.step()
    assert device.core.faults & DeviceFault.WATCHDOG
    assert device.core.applied_current == 0.0
    assert controller.status().faults == ("device_fault: watchdog",)
    assert not last_enabled(device)


def test_device_fault_reaches_the_controller_within_one_period(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.02)
    assert last_enabled(device)
    device.tamper = lambda s: s._replace(faults=int(DeviceFault.OVERCURRENT))
    controller.step()
    assert controller.status().faults == ("device_fault: overcurrent",)
    sample, command = device.commands()[-1]
    # The command written right after the first faulty sample is already disabled.
    assert sample is not None and sample.faults
    assert not command.enable and command.current_setpoint == 0.0
    assert device.commands()[-2][1].enable


@pytest.mark.parametrize(
    ("tamper", "fault"),
    [
        (lambda s: s._replace(joint_angle=math.nan), "nan"),
        (lambda s: s._replace(joint_angle=5.0), "joint_angle_range"),
        (lambda s: s._replace(joint_angle=-2.0), "joint_angle_range"),
    ],
    ids=["nan", "over-max-angle", "under-min-angle"],
)
def test_bad_measurements_fault_and_zero_the_command(
    controller: Controller,
    device: TamperedDevice,
    tamper: Callable[[Sample], Sample],
    fault: str,
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.02)
    assert last_enabled(device)
    mark = len(device.commands())
    device.tamper = tamper
    controller.run_for(0.02)
    assert controller.status().faults[0].startswith(fault)
    tail = device.commands()[mark:]
    assert len(tail) == 20 and all(not c.enable and c.current_setpoint == 0.0 for _, c in tail)
    with pytest.raises(ControllerError, match="faults latched"):
        controller.start_trial(PAPER_BEST, "t2")


def test_velocity_limit_faults(device: TamperedDevice) -> None:
    c = stepped(device, ControlSettings(velocity_limit=0.05))
    try:
        # The virtual hand moves the knee at up to ~1.9 rad/s: well over 0.05 rad/s.
        c.run_for(0.5)
        assert c.status().faults[0].startswith("velocity_limit")
        assert all(not cmd.enable for _, cmd in device.commands())
    finally:
        c.stop()


def test_current_limit_faults_when_the_torque_would_need_too_much_current(
    device: TamperedDevice,
) -> None:
    c = stepped(device, ControlSettings(torque_limit=2.0, current_limit=0.05))
    try:
        strong = StickSlipParams(
            inertia=0.0025, rotary_stiffness=100.0, kinetic_torque=0.5, max_static_torque=1.5
        )
        c.start_trial(strong, "t1")
        c.run_for(0.5)
        assert c.status().faults[0].startswith("current_limit")
        sent = [cmd.current_setpoint for _, cmd in device.commands()]
        assert max(abs(x) for x in sent) <= 0.05
    finally:
        c.stop()


def test_start_trial_needs_a_running_controller(device: TamperedDevice) -> None:
    c = Controller(device, SETTINGS, clock=device.clock)
    with pytest.raises(ControllerError, match="not running"):
        c.start_trial(PAPER_BEST, "t1")
    with pytest.raises(ControllerError, match="no trial"):
        c.end_trial()


def test_second_trial_is_refused_while_one_runs(controller: Controller) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    with pytest.raises(ControllerError, match="'t1' is running"):
        controller.start_trial(PAPER_BEST, "t2")
    controller.end_trial()


def test_recording_is_capped_and_marked_truncated(device: TamperedDevice) -> None:
    c = stepped(device, ControlSettings(max_trial_s=0.05))
    try:
        c.start_trial(PAPER_BEST, "t1")
        c.run_for(0.2)
        recording = c.end_trial()
        assert recording.truncated and len(recording) == 50
        assert recording.quality["ticks"] == 200.0  # quality counts the whole trial
    finally:
        c.stop()


def test_live_stream_is_decimated_batched_and_a_slow_subscriber_drops(
    controller: Controller,
) -> None:
    fast = controller.subscribe(max_batches=100)
    slow = controller.subscribe(max_batches=2)
    controller.run_for(1.0)
    received = fast.poll(0.0)
    # 200 Hz for 1 s of loop time, in batches of 2: exactly 200 samples, 5 ms apart.
    assert len(received) == 200 and fast.dropped == 0
    gaps = np.diff([s.t for s in received])
    np.testing.assert_allclose(gaps, 0.005, atol=1e-9)
    assert slow.dropped == 196
    assert len(slow.poll(0.0)) == 2 * SETTINGS.live_batch
    slow.close()
    assert slow.poll(1.0) == []


def test_live_stream_shows_sticking_only_during_a_trial(controller: Controller) -> None:
    live = controller.subscribe()

    def collect(seconds: float) -> list[LiveSample]:
        controller.run_for(seconds)
        return live.poll(0.0)

    idle = collect(0.4)
    assert idle and all(s.phase == 0 and s.torque == 0.0 for s in idle)
    controller.start_trial(PAPER_BEST, "live-phase")
    during = collect(0.8)
    controller.end_trial()
    assert any(s.phase == 1 for s in during)  # the moving knee sticks at once, θ = 0 → T_smax
    after = collect(0.4)
    assert after and all(s.phase == 0 and s.torque == 0.0 for s in after)


def test_status_reports_live_timing(controller: Controller) -> None:
    controller.run_for(0.3)
    status = controller.status()
    # Virtual time: every tick exactly on its deadline.
    assert status.loop_rate_hz == pytest.approx(1000.0)
    assert status.lateness_max_ms == 0.0 and status.overruns == 0
    assert dict(status.period_histogram)[1.05] == 299
    assert status.device_kind == "sim"


def test_stop_leaves_the_device_disabled(device: TamperedDevice) -> None:
    c = stepped(device)
    c.start_trial(PAPER_BEST, "t1")
    c.run_for(0.05)
    assert last_enabled(device) and c.status().torque_enabled
    c.stop()
    assert not device.commands()[-1][1].enable
    assert not c.status().running


def test_estop_from_the_device_button_latches_in_the_controller(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.02)
    assert last_enabled(device)
    device.tamper = lambda s: s._replace(faults=int(DeviceFault.ESTOP))
    controller.step()
    assert controller.status().estopped
    assert reasons == ["e-stop"]
    assert not last_enabled(device)
    device.tamper = None
    controller.end_trial()
    controller.clear_estop()
    controller.step()
    assert not controller.status().estopped
    controller.run_for(0.05)  # 50 more ticks of fresh, fault-free samples
    assert not controller.status().estopped  # the clear is not undone by stale samples


def test_an_exception_in_the_loop_latches_and_zeroes(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    controller.run_for(0.01)

    def explode(sample: Sample) -> Sample:
        raise ZeroDivisionError("boom")

    device.tamper = explode
    controller.step()
    assert controller.status().faults == ("internal_error: ZeroDivisionError: boom",)
    assert not last_enabled(device)


def test_a_failing_listener_latches_instead_of_stopping_the_loop(
    controller: Controller, device: TamperedDevice
) -> None:
    def broken(reason: str) -> None:
        raise RuntimeError("listener bug")

    controller.add_fault_listener(broken)
    controller.start_trial(PAPER_BEST, "t1")
    controller.step()
    controller.estop()
    controller.run_for(0.01)
    assert controller.status().faults == ("listener_error: RuntimeError: listener bug",)
    assert len(device.commands()) == 11  # every tick still commanded
