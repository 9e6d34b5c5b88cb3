"""Two-interval trials (issue 14, item 3) against the simulated knee, stepped in virtual time:
each interval renders its own stimulus from rest, the pause and the end command zero current,
an e-stop in the second interval zeroes it at once, and both stimuli are checked first."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import numpy.typing as npt
import pytest

from backend.clock import VirtualClock
from backend.control import Controller, ControllerError, ControlSettings
from backend.control.two_interval import TwoIntervalPlan
from backend.model import render
from backend.model.params import StickSlipParams
from tests.control.devices import TamperedDevice
from tests.control.test_device_render import RenderingDevice

REFERENCE = StickSlipParams.from_symbols({"J": 0.01, "k_r": 100.0, "T_k": 0.15, "T_smax": 0.65})
COMPARISON = StickSlipParams.from_symbols({"J": 0.01, "k_r": 100.0, "T_k": 0.15, "T_smax": 0.95})
INTERVAL_S, PAUSE_S = 2.0, 0.5
PERIOD_S = ControlSettings().period_s


def plan(
    first: StickSlipParams = REFERENCE, second: StickSlipParams = COMPARISON
) -> TwoIntervalPlan:
    return TwoIntervalPlan(
        render.from_stick_slip(first), render.from_stick_slip(second), INTERVAL_S, PAUSE_S
    )


def stepped(device: TamperedDevice) -> Controller:
    controller = Controller(device, ControlSettings(), clock=device.clock)
    controller.start(thread=False)
    return controller


@pytest.fixture
def device() -> TamperedDevice:
    return TamperedDevice(VirtualClock())


@pytest.fixture
def controller(device: TamperedDevice) -> Iterator[Controller]:
    c = stepped(device)
    yield c
    c.stop()


def segments(columns: dict[str, npt.NDArray[np.generic]]) -> dict[str, npt.NDArray[np.bool_]]:
    """Row masks of each segment, by the plan's boundaries on the trace's own time, leaving
    out the one row at each boundary whose sample may fall either side."""
    t = np.asarray(columns["t"], dtype=np.float64)
    elapsed = t - t[0]
    bounds = {
        "first": (0.0, INTERVAL_S),
        "pause": (INTERVAL_S, INTERVAL_S + PAUSE_S),
        "second": (INTERVAL_S + PAUSE_S, 2 * INTERVAL_S + PAUSE_S),
        "after": (2 * INTERVAL_S + PAUSE_S, np.inf),
    }
    return {
        name: (elapsed >= low + (PERIOD_S if low > 0 else 0.0)) & (elapsed < high - PERIOD_S)
        for name, (low, high) in bounds.items()
    }


def test_each_interval_renders_its_stimulus_and_the_pause_is_torque_free(
    controller: Controller, device: TamperedDevice
) -> None:
    controller.start_trial(plan(), "two")
    controller.run_for(2 * INTERVAL_S + PAUSE_S + 0.1)
    recording = controller.end_trial()
    columns = dict(recording.columns)
    torque = np.asarray(columns["torque"], dtype=np.float64)
    command = np.asarray(columns["command"], dtype=np.float64)
    rows = segments(columns)
    # the first interval is exactly a one-stimulus trial of the first stimulus
    alone_device = TamperedDevice(VirtualClock())
    alone = stepped(alone_device)
    alone.start_trial(REFERENCE, "alone")
    alone.run_for(INTERVAL_S)
    single = np.asarray(alone.end_trial().columns["torque"], dtype=np.float64)
    alone.stop()
    n = int(rows["first"].sum())
    np.testing.assert_array_equal(torque[:n], single[:n])
    # each interval reaches its own breakaway torque, never the other's
    assert np.abs(torque[rows["first"]]).max() == pytest.approx(REFERENCE.as_symbols()["T_smax"])
    assert np.abs(torque[rows["second"]]).max() == pytest.approx(COMPARISON.as_symbols()["T_smax"])
    # the pause and the time after the second interval: no model torque, no current
    for quiet in ("pause", "after"):
        assert rows[quiet].any()
        assert np.all(torque[rows[quiet]] == 0.0) and np.all(command[rows[quiet]] == 0.0)
    # the second model starts at rest (θ = 0, T = 0) though the first ended deflected
    theta = np.asarray(columns["theta"], dtype=np.float64)
    elapsed = np.asarray(columns["t"], dtype=np.float64) - float(columns["t"][0])
    last_first = int(np.nonzero(elapsed < INTERVAL_S)[0][-1])
    start_second = int(np.nonzero(elapsed >= INTERVAL_S + PAUSE_S)[0][0])
    assert theta[last_first] != 0.0
    assert theta[start_second] == 0.0 and torque[start_second] == 0.0
    assert torque[start_second + 5] != 0.0
    assert recording.renderer == "host"


def test_the_order_is_the_plan_s(controller: Controller) -> None:
    controller.start_trial(plan(first=COMPARISON, second=REFERENCE), "reversed")
    controller.run_for(2 * INTERVAL_S + PAUSE_S)
    columns = dict(controller.end_trial().columns)
    torque = np.asarray(columns["torque"], dtype=np.float64)
    rows = segments(columns)
    assert np.abs(torque[rows["first"]]).max() == pytest.approx(COMPARISON.as_symbols()["T_smax"])
    assert np.abs(torque[rows["second"]]).max() == pytest.approx(REFERENCE.as_symbols()["T_smax"])


def test_estop_in_the_second_interval_zeroes_the_torque(
    controller: Controller, device: TamperedDevice
) -> None:
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    controller.start_trial(plan(), "cut")
    controller.run_for(INTERVAL_S + PAUSE_S + 0.3)
    live = device.commands()[-100:]
    assert all(c.enable for _, c in live) and any(c.current_setpoint != 0.0 for _, c in live)
    controller.estop()
    controller.step()
    assert reasons == ["e-stop"]
    mark = len(device.commands())
    controller.run_for(0.5)  # past the rest of the second interval: nothing comes back
    tail = device.commands()[mark - 1 :]
    assert all(c.estop and not c.enable and c.current_setpoint == 0.0 for _, c in tail)
    assert controller.end_trial().trial_key == "cut"


def test_both_stimuli_are_checked_before_the_trial_starts(
    controller: Controller, device: TamperedDevice
) -> None:
    too_strong = StickSlipParams.from_symbols(
        {"J": 0.01, "k_r": 100.0, "T_k": 0.15, "T_smax": 50.0}
    )
    with pytest.raises(ControllerError, match="second interval's render model is unsafe"):
        controller.start_trial(plan(second=too_strong), "unsafe")
    with pytest.raises(ControllerError, match="first interval's render model is unsafe"):
        controller.start_trial(plan(first=too_strong), "unsafe")
    controller.run_for(0.05)
    assert controller.status().trial_key is None
    assert all(not c.enable for _, c in device.commands())


def test_a_device_that_renders_itself_gets_the_two_interval_trial_on_the_host() -> None:
    device = RenderingDevice(VirtualClock())
    controller = stepped(device)
    controller.start_trial(plan(), "host")
    controller.run_for(0.2)
    assert controller.status().renderer == "host"
    assert device.calls == []  # no upload, no device render
    recording = controller.end_trial()
    assert np.abs(np.asarray(recording.columns["torque"])).max() > 0.0
    controller.stop()


@pytest.mark.parametrize(("interval", "pause"), [(0.0, 1.0), (1.0, -0.1), (float("nan"), 1.0)])
def test_a_plan_needs_positive_intervals_and_a_pause_of_at_least_zero(
    interval: float, pause: float
) -> None:
    model = render.from_stick_slip(REFERENCE)
    with pytest.raises(ValueError, match="seconds must be a finite number"):
        TwoIntervalPlan(model, model, interval, pause)


def test_a_two_interval_trial_longer_than_max_trial_s_is_recorded_whole() -> None:
    """The recording fits the plan (2 × interval + pause), not only the settings' max_trial_s."""
    device = TamperedDevice(VirtualClock())
    controller = Controller(device, ControlSettings(max_trial_s=1.0), clock=device.clock)
    controller.start(thread=False)
    try:
        long_plan = TwoIntervalPlan(
            render.from_stick_slip(REFERENCE), render.from_stick_slip(COMPARISON), 0.8, 0.3
        )
        controller.start_trial(long_plan, "long")
        controller.run_for(long_plan.total_seconds)
        recording = controller.end_trial()
    finally:
        controller.stop()
    assert not recording.truncated
    assert len(recording) == round(long_plan.total_seconds / PERIOD_S)
