"""The C core's float32 model against the Python float64 model (the oracle), step by step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from backend.hardware.firmware_core import CModel
from backend.model import stick_slip
from backend.model.drive import Sinusoid, VirtualHand
from backend.model.estimator import MotionEstimator
from backend.model.params import PAPER_BEST, PAPER_REFERENCE, StickSlipParams
from backend.model.simulation import simulate

STEPS = 100_000
Arrays = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]


def constant(dt: float) -> Arrays:
    t = np.arange(1, STEPS + 1) * dt
    return 0.8 * t, np.full(STEPS, 0.8), np.zeros(STEPS)


def sine(dt: float) -> Arrays:
    t = np.arange(1, STEPS + 1) * dt
    w = 2 * np.pi * 0.7
    return 0.6 * np.sin(w * t), 0.6 * w * np.cos(w * t), -0.6 * w * w * np.sin(w * t)


def hand(dt: float) -> Arrays:
    """A hand trace recorded from the simulated dummy (virtual therapist, encoder-quantised φ),
    with φ̇ and φ̈ from the same estimator the controller uses."""
    trace = simulate(
        PAPER_BEST,
        VirtualHand(reference=Sinusoid(amplitude=0.6, frequency=0.6, center=0.7)),
        duration=STEPS * dt,
        dt=dt,
    )
    phi = trace.columns["phi"][1 : STEPS + 1]
    estimator = MotionEstimator()
    estimator.reset(float(trace.columns["phi"][0]))
    v = np.empty(STEPS)
    a = np.empty(STEPS)
    for i, angle in enumerate(phi):
        v[i], a[i] = estimator.update(float(angle), dt)
    return phi, v, a


def python_run(params: StickSlipParams, motion: Arrays, dt: float) -> tuple[np.ndarray, np.ndarray]:
    phi, v, a = motion
    state = stick_slip.initial_state(0.0 if phi[0] == 0 else float(phi[0] - v[0] * dt), 0.0)
    torque = np.empty(len(phi))
    phase = np.empty(len(phi), dtype=np.uint8)
    step = stick_slip.step
    for i in range(len(phi)):
        state, torque[i] = step(params, state, float(phi[i]), float(v[i]), float(a[i]), dt)
        phase[i] = state.phase
    return torque, phase


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1kHz", "10kHz"])
@pytest.mark.parametrize("shape", [constant, sine, hand], ids=["constant", "sine", "hand"])
@pytest.mark.parametrize("params", [PAPER_BEST, PAPER_REFERENCE], ids=["best", "reference"])
def test_float32_core_follows_the_float64_model(
    firmware_build: Path, params: StickSlipParams, shape: object, dt: float
) -> None:
    # The same trajectory for both: the samples the C core receives are float32, so the
    # oracle is fed exactly those values.
    motion = tuple(
        np.asarray(x, dtype=np.float32).astype(np.float64)
        for x in shape(dt)  # type: ignore[operator]
    )
    phi, v, a = motion
    start = 0.0 if phi[0] == 0 else float(phi[0] - v[0] * dt)
    py_torque, py_phase = python_run(params, motion, dt)  # type: ignore[arg-type]
    c_run = CModel(params, phi=start).run(phi, v, a, dt)

    py_transitions = np.flatnonzero(np.diff(py_phase.astype(int)) != 0) + 1
    assert len(py_transitions) > 20, "the trajectory must exercise stick and slip"
    c_transitions = np.flatnonzero(np.diff(c_run.phase.astype(int)) != 0) + 1
    transitions = np.concatenate([py_transitions, c_transitions])
    # The criterion, to the letter: the phase sequences agree except within one step
    # of a transition (of either sequence) ...
    near = np.zeros(len(phi), dtype=bool)
    for offset in (-1, 0, 1):
        near[np.clip(transitions + offset, 0, len(phi) - 1)] = True
    disagree = np.flatnonzero(py_phase != c_run.phase)
    assert not np.any(~near[disagree]), f"phases differ away from a transition at {disagree[:5]}"
    # ... and the torque RMS difference over all 10⁵ steps, those included, is ≤ 1 % of T_smax.
    error = py_torque - c_run.torque.astype(np.float64)
    rms = float(np.sqrt(np.mean(error**2)))
    assert rms <= 0.01 * params.max_static_torque, (rms, len(disagree))


def event_times(
    params: StickSlipParams, motion: Arrays, dt: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The absolute times [s] of the phase changes, float64 model and C core."""
    phi, v, a = motion
    state = stick_slip.initial_state(0.0, 0.0)
    python: list[float] = []
    for i in range(len(phi)):
        state, _, events = stick_slip.step_with_events(
            params, state, float(phi[i]), float(v[i]), float(a[i]), dt
        )
        python.extend(i * dt + event.offset for event in events)
    c_run = CModel(params, phi=0.0).run(phi, v, a, dt)
    c_times = [step * dt + offset for step, offset, _ in c_run.events]
    assert len(c_times) == len(python) == c_run.event_total
    return np.array(python), np.array(c_times)


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1kHz", "10kHz"])
def test_the_float32_cycle_does_not_drift_off_the_float64_one(
    firmware_build: Path, dt: float
) -> None:
    # At constant velocity every cycle is the same, so a float32 error made the same way in
    # every cycle adds up. Rotating the slip's oscillator step by step did that: after 10⁵ steps
    # at 10 kHz the events were 6 % of a step late (6 µs), and every event that a drift carries
    # over a step boundary is one step of wrong torque (T_smax against T_k). The core evaluates a
    # slip from its start and a stick from its reference sample: the drift stays < 0.5 %.
    motion = tuple(np.asarray(x, dtype=np.float32).astype(np.float64) for x in constant(dt))
    python, c_times = event_times(PAPER_BEST, motion, dt)  # type: ignore[arg-type]
    assert len(python) > 500
    assert float(np.max(np.abs(c_times - python))) < 5e-3 * dt
