"""Render models through the controller: the crepitus-only model renders exactly as the paper's
stick-slip step did, a composed model records each component's torque, an unsafe model is
refused before its trial starts, and only the paper's model goes to a device that renders."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace

import numpy as np
import pytest

from backend.clock import VirtualClock
from backend.control import Controller, ControllerError, ControlSettings
from backend.control.assembly import actuator_for
from backend.control.update import HostRender, Measured
from backend.hardware.profile import load_profile
from backend.model import render, stick_slip
from backend.model.params import PAPER_BEST, StickSlipParams
from backend.model.render import RenderModel, from_dict
from backend.study.presets import load_preset
from tests.control.devices import TamperedDevice
from tests.control.test_device_render import RenderingDevice

PERIODS = (1e-3, 1e-4)  # 1 kHz and 10 kHz


def composed() -> RenderModel:
    """Crepitus in flexion mid-range + lead-pipe rigidity, as the issue's stack test names."""
    parts = [
        load_preset(name).as_dict()["component"][0]
        for name in ("crepitus-flexion-mid-range", "rigidity-lead-pipe")
    ]
    return from_dict({"component": parts})


def motion(dt: float, seconds: float) -> list[Measured]:
    """A knee flexing and extending 0.1–1.1 rad at 0.5 Hz, moving already at the first tick."""
    rows = []
    for i in range(round(seconds / dt)):
        t = (i + 1) * dt
        w = 2 * math.pi * 0.5
        phi = 0.6 + 0.5 * math.sin(w * t + 0.3)
        phi_dot = 0.5 * w * math.cos(w * t + 0.3)
        phi_ddot = -0.5 * w * w * math.sin(w * t + 0.3)
        rows.append(Measured(t, t, phi, phi_dot, phi_ddot, True, None))
    return rows


@pytest.mark.parametrize("dt", PERIODS)
def test_the_crepitus_only_model_renders_the_paper_step_bit_for_bit(dt: float) -> None:
    """Reference: the paper's stick-slip step and actuator chain, written out here."""
    actuator = actuator_for(load_profile(), None)
    host = HostRender(render.from_stick_slip(PAPER_BEST), actuator, -1)
    state: stick_slip.StickSlipState | None = None
    slips = 0
    for measured in motion(dt, 2.0):
        out = host.update(measured, dt)
        if state is None:
            state = stick_slip.initial_state(measured.phi, measured.phi_dot)
        state, torque = stick_slip.step(
            PAPER_BEST, state, measured.phi, measured.phi_dot, measured.phi_ddot, dt
        )
        joint = actuator.saturation.apply(-torque + actuator.compensation.torque(measured.phi_dot))
        assert out.torque.hex() == torque.hex()
        assert out.theta.hex() == state.theta.hex() and out.phase == int(state.phase)
        assert out.current.hex() == (-actuator.conversion.current(joint)).hex()
        assert out.torques == ()
        slips += out.phase == 0
    assert slips > 0  # the motion made it slip, so both phases were compared


@pytest.mark.parametrize("dt", PERIODS)
def test_host_render_sums_the_components_and_reports_each(dt: float) -> None:
    model = composed()
    host = HostRender(model, actuator_for(load_profile(), None), 1)
    state = None
    for measured in motion(dt, 2.0):
        out = host.update(measured, dt)
        if state is None:
            state = render.initial_state(model, measured.phi, measured.phi_dot)
        state, torque = render.step(
            model, state, measured.phi, measured.phi_dot, measured.phi_ddot, dt
        )
        assert out.torques == state.torques and out.torque == torque
        assert out.torque == out.torques[0] + out.torques[1]
        assert (out.theta, out.phase) == render.theta_phase(model, state)


def run_controller(
    model: RenderModel | StickSlipParams, seconds: float = 2.0
) -> dict[str, np.ndarray]:
    clock = VirtualClock()
    controller = Controller(TamperedDevice(clock), ControlSettings(), clock=clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.05)
        controller.start_trial(model, "k")
        assert controller.status().renderer == "host"
        controller.run_for(seconds)
        return controller.end_trial().columns
    finally:
        controller.stop()


def test_a_composed_trial_records_one_torque_column_per_component() -> None:
    columns = run_controller(composed(), 4.0)
    crepitus, rigidity = columns["torque_crepitus"], columns["torque_rigidity"]
    np.testing.assert_array_equal(crepitus + rigidity, columns["torque"])
    phi, phi_dot = columns["phi"], columns["phi_dot"]
    outside = (phi < 0.5) | (phi > 1.3) | (phi_dot < -0.05)
    assert np.any(crepitus != 0.0) and np.all(crepitus[outside & (np.arange(len(phi)) > 0)] == 0)
    # lead-pipe: 0.8 N·m against the motion once the knee has moved 50 mrad since it last
    # reversed (past the 20 mrad presliding spring)
    travel = np.zeros_like(phi)
    start = phi[0]
    for i in range(1, len(phi)):
        if np.sign(phi_dot[i]) != np.sign(phi_dot[i - 1]):
            start = phi[i]
        travel[i] = abs(phi[i] - start)
    moving = (travel > 0.05) & (np.abs(phi_dot) > 0.05)
    assert np.count_nonzero(moving) > len(phi) // 2
    np.testing.assert_allclose(np.abs(rigidity[moving]), 0.8, rtol=0.05)
    assert np.all(np.sign(rigidity[moving]) == np.sign(phi_dot[moving]))


def test_paper_params_and_their_one_component_model_give_the_same_trial() -> None:
    first = run_controller(PAPER_BEST)
    second = run_controller(render.from_stick_slip(PAPER_BEST))
    assert set(first) == set(second) and "torque_crepitus" not in first  # the paper's columns
    for name, column in first.items():
        assert column.tobytes() == second[name].tobytes(), name


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ({"kind": "rigidity", "torque": 5.0}, ["'rigidity'", "peak torque 5 N·m", "2.64 N·m"]),
        (
            {"kind": "contracture", "limit_angle": 1.2, "end_feel": "hard", "stiffness": 900.0},
            ["'contracture'", "toe is too stiff for dt = 0.001 s"],
        ),
    ],
)
def test_an_unsafe_model_is_refused_naming_component_and_parameter(
    table: dict[str, object], words: list[str]
) -> None:
    model = from_dict({"component": [table]})
    clock = VirtualClock()
    device = TamperedDevice(clock)
    controller = Controller(device, ControlSettings(), clock=clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.01)
        with pytest.raises(ControllerError) as error:
            controller.start_trial(model, "unsafe")
        for word in words:
            assert word in str(error.value)
        assert controller.status().trial_key is None
        controller.run_for(0.01)
        assert all(command.current_setpoint == 0.0 for _, command in device.commands())
    finally:
        controller.stop()


def test_the_limits_come_from_the_device_profile() -> None:
    """0.8 N·m of rigidity fits the RE35 dummy but not one with a third of its current."""
    weak = load_profile().with_updates(current_limit=0.4)  # 0.75 N·m at the joint
    clock = VirtualClock()
    controller = Controller(TamperedDevice(clock, weak), ControlSettings(), clock=clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.01)
        with pytest.raises(ControllerError, match=r"'rigidity'.*exceeds what the device"):
            controller.start_trial(load_preset("rigidity-lead-pipe"), "weak")
    finally:
        controller.stop()


def test_a_rendering_device_renders_only_the_paper_crepitus() -> None:
    device = RenderingDevice(VirtualClock())
    controller = Controller(device, ControlSettings(), clock=device.clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.01)
        controller.start_trial(render.from_stick_slip(PAPER_BEST), "paper")
        assert device.uploaded == PAPER_BEST and controller.status().renderer == "device"
        controller.run_for(0.05)
        controller.end_trial()
        controller.step()  # the loop closes the device's render
        assert device.calls == ["upload", "start", "stop"]
        for name, model in (
            ("windowed", load_preset("crepitus-flexion-mid-range")),
            ("composed", composed()),
            ("rigidity", load_preset("rigidity-lead-pipe")),
        ):
            device.calls.clear()
            controller.start_trial(model, name)
            assert controller.status().renderer == "host", name
            controller.run_for(0.05)
            recording = controller.end_trial()
            controller.step()
            assert device.calls == [], name  # no upload, no device render
            assert recording.renderer == "host"
            assert np.any(recording.columns["command"] != 0.0), name
    finally:
        controller.stop()


def test_render_models_cross_to_the_controller_process() -> None:
    """ProcessController pickles the model for the loop's process."""
    model = composed()
    again = pickle.loads(pickle.dumps(model))
    assert again == model and again.columns == model.columns
    assert replace(model, name="x") == model  # the label is not physics


def test_paper_params_only_for_the_plain_one_component_crepitus() -> None:
    assert render.paper_params(render.from_stick_slip(PAPER_BEST)) == PAPER_BEST
    assert render.paper_params(load_preset("crepitus-paper-best")) is not None
    assert render.paper_params(load_preset("crepitus-flexion-mid-range")) is None
    assert render.paper_params(composed()) is None


def test_a_profile_with_no_torque_to_spare_refuses_every_trial_with_a_reason() -> None:
    feeble = load_profile().with_updates(current_limit=0.01)  # 0.019 N·m, under compensation
    clock = VirtualClock()
    controller = Controller(TamperedDevice(clock, feeble), ControlSettings(), clock=clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.01)
        with pytest.raises(ControllerError, match=r"peak torque 0\.8 N·m exceeds what the"):
            controller.start_trial(PAPER_BEST, "feeble")
    finally:
        controller.stop()


class ComponentRenderingDevice(RenderingDevice):
    """A rendering device whose firmware also holds component models."""

    def can_render(self, model: object) -> bool:
        return True

    def upload_render_model(self, model: object) -> None:
        self.calls.append("upload_model")
        self.uploaded_model = model


def test_a_device_that_holds_component_models_renders_a_composed_model() -> None:
    device = ComponentRenderingDevice(VirtualClock())
    controller = Controller(device, ControlSettings(), clock=device.clock)
    controller.start(thread=False)
    try:
        controller.run_for(0.01)
        model = composed()
        controller.start_trial(model, "composed")
        assert controller.status().renderer == "device"
        assert device.uploaded_model == model and device.calls == ["upload_model"]
        controller.run_for(0.05)
        assert device.calls == ["upload_model", "start"]
        recording = controller.end_trial()
        assert recording.renderer == "device"
        # The paper's crepitus still goes as RENDER_PARAMS, not as a component model.
        controller.step()
        device.calls.clear()
        controller.start_trial(render.from_stick_slip(PAPER_BEST), "paper")
        controller.run_for(0.01)
        assert device.calls == ["upload", "start"]
        controller.end_trial()
    finally:
        controller.stop()
