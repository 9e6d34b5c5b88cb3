"""Offline runs: prescribed motion matches theory; the virtual hand produces crepitus."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.model.drive import ConstantVelocity, Sinusoid, VirtualHand
from backend.model.params import PAPER_BEST, StickSlipParams
from backend.model.simulation import TRACE_COLUMNS, simulate


def test_constant_drive_trace_has_the_closed_form_stick_count() -> None:
    params = StickSlipParams(0.01, 100.0, 0.15, 0.65)
    v = 1.0
    trace = simulate(params, ConstantVelocity(velocity=v), duration=2.0, dt=1e-3)
    omega = math.sqrt(100 / 0.01)
    alpha = math.atan2(omega * 0.5 / 100, v)
    period = 2 * 0.5 / (100 * v) + (2 * math.pi - 2 * alpha) / omega
    onsets = [t for t, phase in trace.events if phase == 0]
    assert len(onsets) == pytest.approx(2.0 / period, abs=1.0)
    assert set(trace.columns) == set(TRACE_COLUMNS)
    assert np.all(trace.columns["hand_torque"] == 0.0)


def test_sine_drive_torque_is_bounded_and_changes_sign() -> None:
    trace = simulate(PAPER_BEST, Sinusoid(0.6, 0.5), duration=4.0, dt=1e-3)
    torque = trace.columns["torque"]
    assert np.max(np.abs(torque)) <= PAPER_BEST.max_static_torque + 1e-12
    assert torque.min() < -0.5 and torque.max() > 0.5


def test_hand_drive_renders_stick_slip_and_commands_the_motor() -> None:
    trace = simulate(PAPER_BEST, VirtualHand(), duration=3.0, dt=1e-3)
    phase = trace.columns["phase"]
    assert 0.1 < phase.mean() < 0.9
    assert len(trace.events) > 20
    # The motor is commanded against the presented torque (plus gear-friction compensation).
    command = trace.columns["command"]
    torque = trace.columns["torque"]
    strong = np.abs(torque) > 0.5
    assert np.all(np.sign(command[strong]) == -np.sign(torque[strong]))
    assert np.all(np.isfinite(trace.columns["phi_dot"]))


def test_bad_durations_are_refused() -> None:
    with pytest.raises(ValueError, match="duration must be > 0 s"):
        simulate(PAPER_BEST, VirtualHand(), duration=0.0)
    with pytest.raises(ValueError, match="must not exceed duration"):
        simulate(PAPER_BEST, VirtualHand(), duration=0.01, dt=0.1)


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_hand_drives_a_composed_render_model(dt: float) -> None:
    """Crepitus in flexion mid-range plus lead-pipe rigidity, through the whole simulated loop."""
    from backend.model.render import from_dict
    from backend.study.presets import load_preset

    parts = [load_preset(name).as_dict()["component"][0]
             for name in ("crepitus-flexion-mid-range", "rigidity-lead-pipe")]
    model = from_dict({"component": parts})
    trace = simulate(model, VirtualHand(), duration=4.0, dt=dt)
    columns = trace.columns
    assert trace.component_columns == ("torque_crepitus", "torque_rigidity")
    assert np.allclose(columns["torque"], columns["torque_crepitus"] + columns["torque_rigidity"],
                       atol=1e-12)
    assert np.all(columns["torque_crepitus"][columns["phi_dot"] < 0] == 0.0)  # flexion only
    outside = (columns["phi"] <= 0.5) | (columns["phi"] >= 1.3)
    assert np.all(columns["torque_crepitus"][outside] == 0.0)
    flexing_inside = (columns["phi"] > 0.6) & (columns["phi"] < 1.2) & (columns["phi_dot"] > 0.2)
    assert np.max(columns["torque_crepitus"][flexing_inside]) == pytest.approx(0.8, abs=0.01)
    assert 0.1 < np.mean(columns["phase"][flexing_inside]) < 0.9
    assert np.max(np.abs(columns["torque_rigidity"])) <= 0.8 + 1e-12
    assert np.all(np.isfinite(columns["phi_dot"]))
