"""The controller's safety behaviour against the simulated knee (each item of the supervisor)."""

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest

from backend.control import ControlFlag, Controller, ControllerError, ControlSettings, LiveSample
from backend.hardware.device import DeviceFault, Sample
from backend.model.params import PAPER_BEST, StickSlipParams
from tests.control.devices import TOLERANT_STALE_MS, TamperedDevice, wait_for

SETTINGS = ControlSettings(stale_sample_ms=TOLERANT_STALE_MS)


@pytest.fixture
def device() -> TamperedDevice:
    return TamperedDevice()


@pytest.fixture
def controller(device: TamperedDevice) -> Iterator[Controller]:
    c = Controller(device, SETTINGS)
    c.start()
    yield c
    c.stop()


def last_enabled(device: TamperedDevice) -> bool:
    log = device.commands()
    return bool(log) and log[-1][1].enable


def commands_after(device: TamperedDevice, start: int) -> list[tuple[Sample | None, bool, float]]:
    return [(s, c.enable, c.current_setpoint) for s, c in device.commands()[start:]]


def test_startup_is_torque_free_until_a_trial_starts(
    controller: Controller, device: TamperedDevice
) -> None:
    assert wait_for(lambda: len(device.commands()) > 30)
    log = device.commands()
    assert all(not c.enable and c.current_setpoint == 0.0 for _, c in log)
    status = controller.status()
    assert status.running and status.connected and not status.torque_enabled
    assert status.trial_key is None and status.faults == () and not status.estopped


def test_trial_renders_torque_and_end_trial_zeroes_it(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    assert wait_for(lambda: any(c.enable for _, c in device.commands()))
    assert controller.status().trial_key == "t1"
    time.sleep(0.3)
    recording = controller.end_trial()
    mark = len(device.commands())
    assert recording.trial_key == "t1" and not recording.truncated
    assert set(recording.columns) == {
        "t",
        "phi",
        "phi_dot",
        "theta",
        "torque",
        "command",
        "phase",
        "flags",
    }
    assert recording.columns["phase"].dtype == np.int8
    assert recording.columns["flags"].dtype == np.uint32
    assert len(recording) > 100
    assert np.any(recording.columns["command"] != 0.0)
    assert np.all(np.diff(recording.columns["t"]) >= 0)
    assert wait_for(lambda: len(device.commands()) > mark + 5)
    assert all(not enable for _, enable, _ in commands_after(device, mark + 1))


def test_estop_latches_until_cleared_and_cuts_the_trial(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    time.sleep(0.05)
    controller.estop()
    assert wait_for(lambda: reasons == ["e-stop"])
    mark = len(device.commands())
    time.sleep(0.05)
    tail = device.commands()[mark:]
    assert tail and all(c.estop and not c.enable and c.current_setpoint == 0.0 for _, c in tail)
    assert device.core.faults & DeviceFault.ESTOP
    assert controller.status().estopped
    with pytest.raises(ControllerError, match="e-stop is latched"):
        controller.start_trial(PAPER_BEST, "t2")
    recording = controller.end_trial()  # the cut trial's data is still collected
    assert recording.columns["flags"][-1] & ControlFlag.ESTOPPED
    controller.clear_estop()
    assert wait_for(lambda: device.core.faults == 0)
    controller.start_trial(PAPER_BEST, "t3")
    assert wait_for(lambda: last_enabled(device))
    controller.end_trial()


def test_stale_samples_zero_the_command_and_fault(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    assert wait_for(lambda: last_enabled(device))
    device.freeze = True  # the same sample again and again: host_time no longer advances
    assert wait_for(lambda: any("stale_samples" in f for f in controller.status().faults))
    assert reasons and reasons[0].startswith("stale_samples")
    assert not last_enabled(device)
    device.freeze = False
    controller.end_trial()
    controller.clear_faults()
    assert wait_for(lambda: controller.status().faults == ())


def test_stale_samples_between_trials_show_but_do_not_latch(
    controller: Controller, device: TamperedDevice
) -> None:
    device.freeze = True  # no fresh sample while no trial runs
    assert wait_for(lambda: not controller.status().connected)
    assert controller.status().faults == ()
    assert not last_enabled(device)
    device.freeze = False
    assert wait_for(lambda: controller.status().connected)
    controller.start_trial(PAPER_BEST, "after-gap")  # no clearing needed
    assert wait_for(lambda: last_enabled(device))
    controller.end_trial()


def test_device_fault_reaches_the_controller_within_one_period(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    assert wait_for(lambda: last_enabled(device))
    device.tamper = lambda s: s._replace(faults=int(DeviceFault.OVERCURRENT))
    assert wait_for(lambda: controller.status().faults != ())
    log = device.commands()
    first = next(i for i, (s, _) in enumerate(log) if s is not None and s.faults)
    # The command written right after the first faulty sample is already disabled.
    assert not log[first][1].enable and log[first][1].current_setpoint == 0.0
    assert log[first - 1][1].enable
    assert "overcurrent" in controller.status().faults[0]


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
    controller: Controller, device: TamperedDevice, tamper: object, fault: str
) -> None:
    controller.start_trial(PAPER_BEST, "t1")
    assert wait_for(lambda: last_enabled(device))
    device.tamper = tamper  # type: ignore[assignment]
    assert wait_for(lambda: controller.status().faults != ())
    assert controller.status().faults[0].startswith(fault)
    log = device.commands()
    first = next(i for i, (s, _) in enumerate(log) if s is not None and tamper(s) == s)  # type: ignore[operator]
    assert all(not c.enable and c.current_setpoint == 0.0 for _, c in log[first:])
    with pytest.raises(ControllerError, match="faults latched"):
        controller.start_trial(PAPER_BEST, "t2")


def test_velocity_limit_faults() -> None:
    device = TamperedDevice()
    c = Controller(device, ControlSettings(stale_sample_ms=TOLERANT_STALE_MS, velocity_limit=0.05))
    c.start()
    try:
        # The virtual hand moves the knee at up to ~1.9 rad/s: well over 0.05 rad/s.
        assert wait_for(lambda: c.status().faults != ())
        assert c.status().faults[0].startswith("velocity_limit")
        assert all(not cmd.enable for _, cmd in device.commands())
    finally:
        c.stop()


def test_current_limit_faults_when_the_torque_would_need_too_much_current() -> None:
    device = TamperedDevice()
    c = Controller(
        device,
        ControlSettings(stale_sample_ms=TOLERANT_STALE_MS, torque_limit=2.0, current_limit=0.05),
    )
    c.start()
    try:
        strong = StickSlipParams(
            inertia=0.0025, rotary_stiffness=100.0, kinetic_torque=0.5, max_static_torque=1.5
        )
        c.start_trial(strong, "t1")
        assert wait_for(lambda: c.status().faults != ())
        assert c.status().faults[0].startswith("current_limit")
        sent = [cmd.current_setpoint for _, cmd in device.commands()]
        assert max(abs(x) for x in sent) <= 0.05
    finally:
        c.stop()


def test_start_trial_needs_a_running_controller(device: TamperedDevice) -> None:
    c = Controller(device, SETTINGS)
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
    c = Controller(device, ControlSettings(stale_sample_ms=TOLERANT_STALE_MS, max_trial_s=0.05))
    c.start()
    try:
        c.start_trial(PAPER_BEST, "t1")
        time.sleep(0.2)
        recording = c.end_trial()
        assert recording.truncated and len(recording) == 50
    finally:
        c.stop()


def test_live_stream_is_decimated_batched_and_a_slow_subscriber_drops(
    controller: Controller,
) -> None:
    fast = controller.subscribe()
    slow = controller.subscribe(max_batches=2)
    time.sleep(0.5)
    received = []
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        received.extend(fast.poll(0.05))
    # 100 Hz over ~1 s: roughly 100 samples; generous bounds for a loaded machine.
    assert 30 <= len(received) <= 130
    assert fast.dropped == 0
    times = [s.t for s in received]
    assert times == sorted(times)
    assert slow.dropped > 0
    assert len(slow.poll(0.0)) <= 2 * SETTINGS.live_batch
    slow.close()
    assert slow.poll(1.0) == []


def test_live_stream_shows_sticking_only_during_a_trial(controller: Controller) -> None:
    live = controller.subscribe()

    def collect(seconds: float) -> list[LiveSample]:
        out: list[LiveSample] = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            out.extend(live.poll(0.05))
        return out

    idle = collect(0.4)
    assert idle and all(s.phase == 0 and s.torque == 0.0 for s in idle)
    controller.start_trial(PAPER_BEST, "live-phase")
    during = collect(0.8)
    controller.end_trial()
    assert any(s.phase == 1 for s in during)  # the moving knee sticks at once, θ = 0 → T_smax
    after = collect(0.4)
    assert after and all(s.phase == 0 and s.torque == 0.0 for s in after[5:])


def test_status_reports_live_timing(controller: Controller) -> None:
    time.sleep(0.3)
    status = controller.status()
    assert 300 < status.loop_rate_hz < 1100
    assert status.lateness_max_ms >= status.lateness_p99_ms >= status.lateness_p50_ms >= 0
    assert sum(count for _, count in status.period_histogram) > 100
    assert status.device_kind == "sim"


def test_stop_leaves_the_device_disabled(device: TamperedDevice) -> None:
    c = Controller(device, SETTINGS)
    c.start()
    c.start_trial(PAPER_BEST, "t1")
    time.sleep(0.05)
    c.stop()
    assert not device.commands()[-1][1].enable
    assert not c.status().running


def test_estop_from_the_device_button_latches_in_the_controller(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(PAPER_BEST, "t1")
    assert wait_for(lambda: last_enabled(device))
    device.tamper = lambda s: s._replace(faults=int(DeviceFault.ESTOP))
    assert wait_for(lambda: controller.status().estopped)
    assert reasons == ["e-stop"]
    assert not last_enabled(device)
    device.tamper = None
    controller.end_trial()
    controller.clear_estop()
    assert wait_for(lambda: not controller.status().estopped)
    time.sleep(0.05)
    assert not controller.status().estopped  # the clear is not undone by stale samples
