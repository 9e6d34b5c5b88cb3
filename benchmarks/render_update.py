"""Benchmark of the controller's host renderer per tick (``HostRender.update``). Prints one JSON
object.

All on one prescribed flexion–extension (0.6 ± 0.5 rad at 0.5 Hz, 1 kHz), median of repeats,
CPU time of this process:

* ``baseline_ns``: the update as it was before render models, written out here: the paper's
  ``stick_slip.step`` with the best parameters and the actuator chain;
* ``paper_ns``: ``HostRender`` with the crepitus-only model (it steps ``stick_slip.step``
  itself), and its ``paper_ratio`` to the baseline;
* ``composed_ns``: ``HostRender`` with crepitus in flexion mid-range + lead-pipe rigidity
  (``render.step``, per-component torques), and ``composed_ratio``;
* ``largest_ns``: ``HostRender`` with the costliest preset, its name and ``largest_ratio``.

Each is a fraction of the 1 ms loop period (``*_ns / 1e6``). Run:
``.venv/bin/python benchmarks/render_update.py``.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable

from backend.control.assembly import actuator_for
from backend.control.update import HostRender, Measured
from backend.hardware.profile import load_profile
from backend.model import render, stick_slip
from backend.model.params import PAPER_BEST
from backend.model.render import RenderModel, from_dict
from backend.study.presets import load_preset, preset_names

REPEATS = 5
TICKS = 20_000
DT = 1e-3
ACTUATOR = actuator_for(load_profile(), None)


def motion() -> list[Measured]:
    w = 2 * math.pi * 0.5
    rows = []
    for i in range(TICKS):
        t = i * DT
        phi = 0.6 + 0.5 * math.sin(w * t)
        rows.append(Measured(t, t, phi, 0.5 * w * math.cos(w * t), -0.5 * w * w * math.sin(w * t),
                             True, None))
    return rows


class Baseline:
    """The host update before render models: the paper's step and the actuator chain."""

    def __init__(self) -> None:
        self.state: stick_slip.StickSlipState | None = None

    def update(self, m: Measured, period: float) -> tuple[float, ...]:
        state = self.state
        if state is None:
            state = stick_slip.initial_state(m.phi, m.phi_dot)
        self.state, torque = stick_slip.step(PAPER_BEST, state, m.phi, m.phi_dot, m.phi_ddot,
                                             period)
        compensation = ACTUATOR.compensation.torque(m.phi_dot)
        joint = ACTUATOR.saturation.apply(-torque + compensation)
        current = ACTUATOR.conversion.current(joint)
        return (current, torque, compensation - joint, self.state.theta, int(self.state.phase))


def cost_ns(make: Callable[[], Baseline | HostRender], rows: list[Measured]) -> float:
    samples = []
    for _ in range(REPEATS):
        update = make()
        t0 = time.process_time_ns()
        for measured in rows:
            update.update(measured, DT)
        samples.append((time.process_time_ns() - t0) / len(rows))
    return statistics.median(samples)


def host(model: RenderModel) -> Callable[[], HostRender]:
    return lambda: HostRender(model, ACTUATOR, 1)


def main() -> None:
    rows = motion()
    composed = from_dict({"component": [
        load_preset(name).as_dict()["component"][0]
        for name in ("crepitus-flexion-mid-range", "rigidity-lead-pipe")
    ]})
    baseline = cost_ns(Baseline, rows)
    paper = cost_ns(host(render.from_stick_slip(PAPER_BEST)), rows)
    mixed = cost_ns(host(composed), rows)
    presets = {name: cost_ns(host(load_preset(name)), rows) for name in preset_names()}
    largest = max(presets, key=lambda name: presets[name])
    print(json.dumps({
        "baseline_ns": baseline,
        "paper_ns": paper,
        "paper_ratio": paper / baseline,
        "composed_ns": mixed,
        "composed_ratio": mixed / baseline,
        "largest_preset": largest,
        "largest_ns": presets[largest],
        "largest_ratio": presets[largest] / baseline,
    }, indent=2))


if __name__ == "__main__":
    main()
