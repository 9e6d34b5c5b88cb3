"""slip_transient: a decaying sinusoid at each slip onset, at its frequency and decay rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.model import render
from backend.model.components import ComponentError, DeviceLimits
from backend.model.components.crepitus import CrepitusParams
from backend.model.components.slip_transient import SlipTransientParams, energy_per_event
from backend.model.render import Component, RenderModel
from backend.study.presets import load_preset
from tests.model.components.helpers import constant, run, sine, spectrum_peak

TRIGGER = CrepitusParams()  # the paper's best, everywhere


def model(**kwargs: float) -> RenderModel:
    transient = SlipTransientParams(trigger=TRIGGER, **kwargs)
    return RenderModel(
        (Component("crepitus", "crepitus", TRIGGER),
         Component("slip_transient", "slip_transient", transient))
    )


def test_transients_start_at_slip_onsets(dt: float) -> None:
    result = run(model(amplitude=2.0, decay=0.02, frequency=90.0), constant(0.1), dt, 1.0)
    transient = result.parts[:, 1]
    onsets = np.flatnonzero((result.phase[:-1] == 1) & (result.phase[1:] == 0)) + 1
    assert len(onsets) >= 3
    assert np.all(transient[: onsets[0] + 1] == 0.0)  # nothing before the first slip
    for onset in onsets:  # the first lobe of each follows its onset within a few samples
        lobe = transient[onset : onset + round(1 / (4 * 90.0 * dt)) + 2]
        assert np.max(lobe) > 0.5 * 2.0 * 0.1 * math.exp(-1 / (4 * 90 * 0.02))


@pytest.mark.parametrize("frequency", [60.0, 90.0, 120.0])
def test_transient_rings_at_its_frequency(dt: float, frequency: float) -> None:
    result = run(model(amplitude=2.0, decay=0.03, frequency=frequency), constant(0.1), dt, 1.0)
    onsets = np.flatnonzero((result.phase[:-1] == 1) & (result.phase[1:] == 0)) + 1
    segment = result.parts[onsets[0] : onsets[1], 1]
    assert spectrum_peak(segment, dt, low=10.0) == pytest.approx(frequency, abs=2.0)


def test_transient_decays_at_its_rate(dt: float) -> None:
    tau = 0.02
    result = run(model(amplitude=2.0, decay=tau, frequency=90.0), constant(0.1), dt, 1.0)
    onsets = np.flatnonzero((result.phase[:-1] == 1) & (result.phase[1:] == 0)) + 1
    segment = result.parts[onsets[0] : onsets[0] + round(5 * tau / dt), 1]
    # Local maxima of the ringing, and a straight-line fit of their logarithm against time.
    inner = segment[1:-1]
    peaks = np.flatnonzero((inner > segment[:-2]) & (inner >= segment[2:]) & (inner > 0)) + 1
    slope = np.polyfit(peaks * dt, np.log(segment[peaks]), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=0.08)


def test_energy_per_event_is_taken_from_the_wearer_at_constant_velocity(dt: float) -> None:
    params = SlipTransientParams(trigger=TRIGGER, amplitude=2.0, decay=0.02, frequency=90.0)
    v = 0.1
    result = run(model(amplitude=2.0, decay=0.02, frequency=90.0), constant(v), dt, 1.0)
    onsets = np.flatnonzero((result.phase[:-1] == 1) & (result.phase[1:] == 0)) + 1
    transient = result.parts[:, 1]
    work = float(np.sum(transient[onsets[0] : onsets[1]]) * v * dt)
    expected = energy_per_event(params, v)
    assert expected > 0.0
    assert work == pytest.approx(expected, rel=0.1)
    assert abs(work) <= params.max_torque * v * params.decay


def test_model_with_a_transient_stays_passive_over_each_cycle(dt: float) -> None:
    result = run(model(amplitude=0.15, decay=0.015, frequency=90.0, max_torque=0.25),
                 sine(0.6, 0.5, 0.6), dt, 6.0)
    work = result.work()
    ends = [round(k * 2.0 / dt) for k in (1, 2, 3)]
    assert np.all(np.diff(np.concatenate(([0.0], work[ends]))) > 0.0)


def test_frequency_is_checked_against_the_period_and_the_bandwidth() -> None:
    fast = model(frequency=200.0)
    with pytest.raises(render.RenderModelError, match=r"frequency \[Hz\] must be ≤ 1/\(6·dt\)"):
        render.validate(fast, 1e-3)
    render.validate(fast, 1e-4)
    with pytest.raises(render.RenderModelError, match=r"quarter of the current bandwidth"):
        render.validate(model(frequency=120.0), 1e-4, DeviceLimits(current_bandwidth_hz=400.0))
    with pytest.raises(ComponentError, match=r"decay \[s\] must be in \(0, 1\]"):
        SlipTransientParams(trigger=TRIGGER, decay=0.0)


def test_sharing_the_trigger_with_an_equal_component_changes_nothing(dt: float) -> None:
    """A transient following an equal roughness reuses its state; the torque is the same as
    the transient stepping its own copy of the trigger."""
    grinding = load_preset("crepitus-grinding")
    assert grinding.steps[1][2] == 0  # the slip transient follows component 0
    alone = RenderModel((grinding.components[1],))
    shared = run(grinding, sine(0.7, 0.5, 0.9), dt, 2.0)
    single = run(alone, sine(0.7, 0.5, 0.9), dt, 2.0)
    assert np.array_equal(shared.parts[:, 1], single.parts[:, 0])
    assert np.count_nonzero(single.parts[:, 0]) > 0.1 * len(single.t)
