"""The controller side of device-side rendering, against a fake rendering device in virtual
time (the contract in backend/hardware/device.py; the serial device implements it)."""

from dataclasses import replace

import numpy as np
import pytest

from backend.clock import VirtualClock
from backend.control import Controller, ControllerError, ControlSettings
from backend.hardware.device import DeviceError, DeviceInfo, Sample
from backend.model.params import PAPER_BEST, StickSlipParams
from tests.control.devices import TamperedDevice


class RenderingDevice(TamperedDevice):
    """A simulated knee whose 'firmware' claims to render: it logs the contract's calls and
    reports a scripted torque and phase in its samples while rendering."""

    def __init__(self, clock: VirtualClock, refuse: str | None = None) -> None:
        super().__init__(clock)
        self.calls: list[str] = []
        self.uploaded: StickSlipParams | None = None
        self.rendering = False
        self.refuse = refuse

    @property
    def renders_on_device(self) -> bool:
        return True

    def open(self) -> DeviceInfo:
        return replace(super().open(), render_rate_hz=10_000.0)

    def upload_render_params(self, params: object) -> None:
        self.calls.append("upload")
        if self.refuse is not None:
            raise DeviceError(f"device refused {self.refuse}: above what the motor can present")
        assert isinstance(params, StickSlipParams)
        self.uploaded = params

    def start_render(self) -> None:
        self.calls.append("start")
        self.rendering = True

    def stop_render(self) -> None:
        self.calls.append("stop")
        self.rendering = False

    def read_sample(self) -> Sample | None:
        sample = super().read_sample()
        if sample is None or not self.rendering:
            return sample
        phase = 1 if sample.seq % 10 < 7 else 0
        rendered = sample._replace(torque=0.01 * (sample.seq % 50), phase=phase, slip_events=3)
        self._last_read = rendered  # what the command log pairs with the next command
        return rendered


def stepped(device: RenderingDevice) -> Controller:
    controller = Controller(device, ControlSettings(), clock=device.clock)
    controller.start(thread=False)
    return controller


def test_a_rendering_device_gets_the_params_and_the_loop_only_sends_heartbeats() -> None:
    device = RenderingDevice(VirtualClock())
    controller = stepped(device)
    try:
        controller.run_for(0.01)
        controller.start_trial(PAPER_BEST, "on-device")
        assert device.calls == ["upload"] and device.uploaded == PAPER_BEST  # between trials
        mark = len(device.commands())
        controller.run_for(0.2)
        assert device.calls == ["upload", "start"]
        recording = controller.end_trial()
        controller.step()
        assert device.calls == ["upload", "start", "stop"]
    finally:
        controller.stop()
    during = device.commands()[mark : mark + 200]
    assert all(c.enable and c.current_setpoint == 0.0 for _, c in during)  # heartbeats
    assert recording.renderer == "device" and recording.render_rate_hz == 10_000.0
    # The recording holds what the device says it presented, not a host model's torque.
    rendered = [(s.torque, s.phase) for s, _ in during[1:] if s is not None]
    torque, phase = recording.columns["torque"], recording.columns["phase"]
    np.testing.assert_allclose(torque[1:], [t for t, _ in rendered])
    assert phase[1:].tolist() == [p for _, p in rendered]
    np.testing.assert_allclose(recording.columns["torque_commanded"], torque)
    assert np.all(recording.columns["command"] == 0.0)


def test_a_refused_parameter_is_named_and_no_trial_starts() -> None:
    device = RenderingDevice(VirtualClock(), refuse="max_static_torque")
    controller = stepped(device)
    try:
        with pytest.raises(ControllerError, match=r"refused the parameters: .*max_static_torque"):
            controller.start_trial(PAPER_BEST, "refused")
        controller.run_for(0.01)
        assert controller.status().trial_key is None and device.calls == ["upload"]
        assert not device.commands()[-1][1].enable
    finally:
        controller.stop()


def test_an_estop_stops_the_device_renderer_at_once() -> None:
    device = RenderingDevice(VirtualClock())
    controller = stepped(device)
    try:
        controller.start_trial(PAPER_BEST, "cut")
        controller.run_for(0.05)
        controller.estop()
        controller.step()
        assert device.calls == ["upload", "start", "stop"] and not device.rendering
        assert not device.commands()[-1][1].enable
        assert controller.end_trial().renderer == "device"
        controller.run_for(0.01)  # the cut trial closes: the device is not told again
        assert device.calls == ["upload", "start", "stop"]
    finally:
        controller.stop()


def test_while_the_device_renders_the_stale_limit_is_its_render_watchdog() -> None:
    """The host's second line fits device rendering: no fresh sample for 150 ms (over the 15 ms
    host limit) does not cut a device-rendered trial; past the render watchdog it does."""
    clock = VirtualClock()
    device = RenderingDevice(clock)
    assert device.profile.render_watchdog_ms == 250
    controller = stepped(device)
    reasons: list[str] = []
    controller.add_fault_listener(reasons.append)
    try:
        controller.start_trial(PAPER_BEST, "stale")
        controller.run_for(0.05)
        device.freeze = True  # the same sample again and again: host_time no longer advances
        controller.run_for(0.150)
        assert controller.status().faults == () and reasons == []
        assert device.commands()[-1][1].enable  # the heartbeat goes on
        controller.run_for(0.100)  # the frozen sample is now 250 ms old: still within
        assert controller.status().faults == ()
        controller.step()
        assert reasons == ["stale_samples: latest sample 251 ms old (limit 250 ms)"]
        assert device.calls[-1] == "stop" and not device.commands()[-1][1].enable
        device.freeze = False
        assert controller.end_trial().renderer == "device"
    finally:
        controller.stop()


def test_connected_follows_the_render_watchdog_while_the_device_renders() -> None:
    """A 50 ms gap in fresh samples is past the host's 15 ms stale limit (the status shows the
    link down between trials) but within the 250 ms render watchdog while the device renders
    the trial itself (the status stays connected, as the loop's own check does)."""
    device = RenderingDevice(VirtualClock())
    controller = stepped(device)
    try:
        controller.run_for(0.05)
        assert controller.status().connected
        device.freeze = True
        controller.run_for(0.05)
        assert not controller.status().connected
        device.freeze = False
        controller.run_for(0.01)
        controller.start_trial(PAPER_BEST, "gap")
        controller.run_for(0.02)
        assert controller.status().renderer == "device"
        device.freeze = True
        controller.run_for(0.05)
        status = controller.status()
        assert status.connected and status.faults == () and status.trial_key == "gap"
        device.freeze = False
        controller.end_trial()
    finally:
        controller.stop()
