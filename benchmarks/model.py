"""Benchmark of the crepitus model and the simulated dummy. Prints one JSON object.

* ``step_ns``: nanoseconds per model step in CPython (median of repeats; target ≤ 3000 ns),
  at constant velocity with the paper's best parameters (a realistic stick/slip mix).
* ``hand_sim_realtime_factor``: simulated seconds per second of the hand-driven simulator at
  1 kHz (median of repeats, CPU time of this process; target ≥ 200).
* ``period_error``: the stick-slip cycle period at dt = 1 ms against the closed form, for this
  model and for a plain semi-implicit Euler discretisation of the same equations (the usual
  textbook implementation), measured in the same run.
* ``python_reference_ns``: a plain float loop's cost per iteration, measured in the same run,
  so numbers from a loaded 2-core machine can be judged against the machine's speed then.
* ``symptoms``: the symptom library (issue 12), all on one prescribed flexion–extension
  (0.9 ± 0.8 rad at 0.5 Hz, 1 kHz) and as ratios to the crepitus-only step measured on the same
  motion in the same run (``baseline_ns``, ``stick_slip.step`` with the paper's best):
  ``component_step`` per component kind (its own ``step``, the preset that uses it),
  ``preset_step`` per preset (``render.step`` on the whole model), ``largest_preset`` (the
  costliest; goal ≤ 3× the baseline) and ``hand_sim`` (real-time factor of the hand-driven
  simulator with that preset against the crepitus-only simulator).

Run: ``.venv/bin/python benchmarks/model.py``.
"""

from __future__ import annotations

import itertools
import json
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

from backend.model import render, stick_slip
from backend.model.drive import VirtualHand
from backend.model.params import PAPER_BEST, PAPER_REFERENCE, StickSlipParams
from backend.model.render import RenderModel
from backend.model.simulation import simulate
from backend.study.presets import load_preset, preset_names

REPEATS = 7


def python_reference_ns(n: int = 200_000) -> float:
    samples = []
    for _ in range(REPEATS):
        x = 0.0
        t0 = time.process_time_ns()
        for i in range(n):
            x = x * 0.5 + i * 1e-3
        samples.append((time.process_time_ns() - t0) / n)
    return statistics.median(samples)


def step_ns(params: StickSlipParams, n: int = 100_000) -> dict[str, float]:
    v = 1.0
    dt = 1e-3
    samples = []
    stick_fraction = 0.0
    for _ in range(REPEATS):
        state = stick_slip.initial_state(0.0, v)
        step = stick_slip.step
        sticks = 0
        t0 = time.process_time_ns()
        for i in range(1, n + 1):
            state, _ = step(params, state, v * i * dt, v, 0.0, dt)
            sticks += state.phase
        samples.append((time.process_time_ns() - t0) / n)
        stick_fraction = sticks / n
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "stick_fraction": stick_fraction,
    }


def hand_realtime_factor(duration: float = 5.0) -> dict[str, float]:
    factors = []
    for _ in range(REPEATS):
        t0 = time.process_time()
        simulate(PAPER_BEST, VirtualHand(), duration=duration, dt=1e-3)
        factors.append(duration / (time.process_time() - t0))
    return {"median": statistics.median(factors), "max": max(factors)}


def closed_form_period(params: StickSlipParams, v: float) -> float:
    omega = params.natural_frequency
    delta = params.max_static_torque - params.kinetic_torque
    alpha = math.atan2(omega * delta / params.rotary_stiffness, v)
    return 2 * delta / (params.rotary_stiffness * v) + (2 * math.pi - 2 * alpha) / omega


def euler_onsets(params: StickSlipParams, v: float, dt: float, duration: float) -> list[float]:
    """The same equations, discretised the plain way: semi-implicit Euler, phase tests at
    sample instants only."""
    k_r, inertia = params.rotary_stiffness, params.inertia
    theta, theta_dot, sticking, direction = 0.0, v, True, 0
    onsets = []
    for i in range(1, round(duration / dt) + 1):
        if sticking:
            theta += v * dt
            theta_dot = v
            if abs(k_r * theta) >= params.max_static_torque:
                sticking = False
                direction = 1 if theta > 0 else -1
                onsets.append(i * dt)
        else:
            theta_dot += dt * (direction * params.kinetic_torque - k_r * theta) / inertia
            theta += dt * theta_dot
            if direction * (v - theta_dot) <= 0:
                sticking, theta_dot = True, v
    return onsets


def exact_onsets(params: StickSlipParams, v: float, dt: float, duration: float) -> list[float]:
    state = stick_slip.initial_state(0.0, v)
    onsets = []
    for i in range(round(duration / dt)):
        state, _, events = stick_slip.step_with_events(
            params, state, v * (i + 1) * dt, v, 0.0, dt
        )
        onsets.extend(i * dt + e.offset for e in events if e.phase is stick_slip.Phase.SLIP)
    return onsets


def period_error(params: StickSlipParams, v: float = 1.0, dt: float = 1e-3) -> dict[str, float]:
    expected = closed_form_period(params, v)
    result: dict[str, float] = {"closed_form_s": expected}
    for name, onsets in (
        ("this_model", exact_onsets(params, v, dt, 3.0)),
        ("semi_implicit_euler", euler_onsets(params, v, dt, 3.0)),
    ):
        periods = [b - a for a, b in itertools.pairwise(onsets[1:])]
        mean = statistics.fmean(periods)
        result[f"{name}_mean_s"] = mean
        result[f"{name}_rel_error"] = abs(mean - expected) / expected
        result[f"{name}_max_rel_error"] = max(abs(p - expected) / expected for p in periods)
    euler = result["semi_implicit_euler_rel_error"]
    ours = result["this_model_rel_error"]
    result["error_ratio_euler_over_this"] = euler / ours if ours > 0 else math.inf
    return result


def _motion(n: int, dt: float = 1e-3) -> list[tuple[float, float, float]]:
    w = 2 * math.pi * 0.5
    return [
        (0.9 + 0.8 * math.sin(w * i * dt), 0.8 * w * math.cos(w * i * dt),
         -0.8 * w * w * math.sin(w * i * dt))
        for i in range(1, n + 1)
    ]


def _time_steps(
    step: Callable[..., tuple[Any, float]], params: Any, state: Any,
    motion: list[tuple[float, float, float]],
) -> float:
    """Median ns per step over REPEATS passes of the motion."""
    dt = 1e-3
    samples = []
    for _ in range(REPEATS):
        s = state
        t0 = time.process_time_ns()
        for phi, v, a in motion:
            s, _ = step(params, s, phi, v, a, dt)
        samples.append((time.process_time_ns() - t0) / len(motion))
    return statistics.median(samples)


def _hand_factor(rendering: StickSlipParams | RenderModel, duration: float = 3.0) -> float:
    factors = []
    for _ in range(REPEATS):
        t0 = time.process_time()
        simulate(rendering, VirtualHand(), duration=duration, dt=1e-3)
        factors.append(duration / (time.process_time() - t0))
    return statistics.median(factors)


def symptoms(n: int = 20_000) -> dict[str, Any]:
    """Costs of the symptom library relative to the crepitus-only step, same motion, same run."""
    motion = _motion(n)
    phi0 = motion[0][0]
    baseline = _time_steps(stick_slip.step, PAPER_BEST, stick_slip.initial_state(phi0), motion)
    models = {name: load_preset(name) for name in preset_names()}
    components: dict[str, dict[str, float | str]] = {}
    for name, model in models.items():
        for component in model.components:
            if component.kind in components:
                continue
            spec = component.spec
            cost = _time_steps(
                spec.step, component.params, spec.initial_state(component.params, phi0, 0.0),
                motion,
            )
            components[component.kind] = {
                "preset": name, "ns": cost, "ratio": cost / baseline,
            }
    presets: dict[str, dict[str, float]] = {}
    for name, model in models.items():
        cost = _time_steps(render.step, model, render.initial_state(model, phi0), motion)
        presets[name] = {"ns": cost, "ratio": cost / baseline}
    largest = max(presets, key=lambda name: presets[name]["ns"])
    crepitus_factor = _hand_factor(PAPER_BEST)
    largest_factor = _hand_factor(models[largest])
    return {
        "baseline_ns": baseline,
        "component_step": components,
        "preset_step": presets,
        "largest_preset": {"name": largest, **presets[largest], "ratio_goal": 3.0},
        "hand_sim": {
            "crepitus_only_realtime_factor": crepitus_factor,
            "largest_preset_realtime_factor": largest_factor,
            "ratio": largest_factor / crepitus_factor,
        },
    }


def main() -> None:
    reference = python_reference_ns()
    best = step_ns(PAPER_BEST)
    report = {
        "python_reference_ns": reference,
        "step_ns": best,
        "step_ns_target": 3000,
        "step_over_reference": best["median"] / reference,
        "hand_sim_realtime_factor": hand_realtime_factor(),
        "hand_sim_realtime_target": 200,
        "period_error_dt_1ms": {
            "paper_best": period_error(PAPER_BEST),
            "paper_reference": period_error(PAPER_REFERENCE),
        },
        "symptoms": symptoms(),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
