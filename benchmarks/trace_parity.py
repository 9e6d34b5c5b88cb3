"""Bit-for-bit parity of the control path between two versions of the lab, in virtual time.

Runs a set of scenarios on a :class:`~backend.clock.VirtualClock` and records, for each, every
trace column (as bytes), the recording's quality, the live stream's batches, every sample the
loop read and every command it wrote (the device exchange), the loop's timing snapshot and
the faults, e-stop and cut reasons. ``--save FILE`` writes them (pickled); ``--compare FILE``
runs the scenarios again and prints, as JSON, whether each is identical and its first
differences from the saved run (exit 1 if any).

Save from the previous version (a checkout of it at PREVIOUS), then compare after each change
of the hot path:

    PYTHONPATH=PREVIOUS .venv/bin/python benchmarks/trace_parity.py --tree PREVIOUS \\
        --save /tmp/parity_previous.pickle
    .venv/bin/python benchmarks/trace_parity.py --compare /tmp/parity_previous.pickle

Floats are compared as their bit patterns (``float.hex``; NaN equals NaN of the same bits).
Scenarios: a host-rendered trial (the paper's model), a device-rendered trial (a rendering
fake), a two-interval trial, a multi-component symptom trial, trials cut by an e-stop and by
a host stall (stale samples, the device's watchdog, the catch-up cap, a clear), a
calibration sweep, and a trial past its recording's capacity.
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import sys
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any

_parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
_parser.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1])
_group = _parser.add_mutually_exclusive_group(required=True)
_group.add_argument("--save", type=Path, metavar="FILE")
_group.add_argument("--compare", type=Path, metavar="FILE")
_parser.add_argument("--only", default=None, help="comma-separated scenario names")
ARGS = _parser.parse_args()
sys.path.insert(0, str(ARGS.tree.resolve()))

from backend.clock import VirtualClock  # noqa: E402
from backend.control import Controller, ControlSettings  # noqa: E402
from backend.control.calibration import SweepPlan, calibrate  # noqa: E402
from backend.control.two_interval import TwoIntervalPlan  # noqa: E402
from backend.hardware.device import Command, Sample  # noqa: E402
from backend.hardware.profile import load_profile  # noqa: E402
from backend.hardware.profiled_knee import KneeTruth  # noqa: E402
from backend.hardware.sim_device import SimulatedDevice  # noqa: E402
from backend.model import render  # noqa: E402
from backend.model.params import PAPER_BEST, StickSlipParams  # noqa: E402
from backend.study.presets import load_preset  # noqa: E402
from tests.control.test_device_render import RenderingDevice  # noqa: E402


def canonical(value: object) -> Any:
    """``value`` with every float as its hex bit pattern (NaN included), containers as tuples."""
    if isinstance(value, float):
        if math.isnan(value):
            return ("nan", value.hex(), str(value))
        return value.hex()
    if isinstance(value, bool | int | str | bytes) or value is None:
        return value
    if isinstance(value, dict):
        return {k: canonical(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return tuple(canonical(v) for v in value)
    if hasattr(value, "dtype") and hasattr(value, "tobytes"):  # numpy scalars and arrays
        return (str(value.dtype), value.tobytes())  # type: ignore[union-attr]
    raise TypeError(f"cannot canonicalise {type(value).__name__}")


class LoggedDevice(SimulatedDevice):
    """The simulated device, logging each sample read and each command written, in order."""

    def __init__(self, clock: VirtualClock, **kwargs: Any) -> None:
        super().__init__(clock=clock, **kwargs)
        self.exchange: list[tuple[str, object]] = []

    def read_sample(self) -> Sample | None:
        sample = super().read_sample()
        self.exchange.append(("read", None if sample is None else tuple(sample)))
        return sample

    def write_command(self, command: Command) -> None:
        self.exchange.append(("write", tuple(command)))
        super().write_command(command)


def _run(
    device: SimulatedDevice,
    body: Callable[[Controller, VirtualClock], list[object]],
    settings: ControlSettings | None = None,
) -> dict[str, object]:
    """``body`` on a stepped controller of ``device`` with the live stream subscribed."""
    clock = device.clock
    assert isinstance(clock, VirtualClock)
    controller = Controller(device, settings or ControlSettings(), clock=clock)
    controller.start(thread=False)
    live = controller.subscribe(max_batches=1_000_000)
    try:
        recordings = body(controller, clock)
        timing = controller.timing_snapshot()
        status = controller.status()
    finally:
        controller.stop()
    batches = list(live._batches)
    out: dict[str, object] = {
        "recordings": [_recording(r) for r in recordings],
        "live": batches,
        "timing": tuple(timing),
        "status": {f.name: getattr(status, f.name) for f in fields(status)},
        "faults": controller.requests.faults,
        "estopped": controller.requests.estopped,
    }
    return out


def _recording(recording: object) -> dict[str, object]:
    if not hasattr(recording, "columns"):
        return {"value": recording}
    r: Any = recording
    return {
        "key": r.trial_key,
        "columns": {name: column for name, column in r.columns.items()},
        "truncated": r.truncated,
        "quality": dict(r.quality),
        "renderer": r.renderer,
        "rate": r.render_rate_hz,
    }


def _host(controller: Controller, clock: VirtualClock) -> list[object]:
    controller.run_for(0.1)
    controller.start_trial(PAPER_BEST, "host")
    controller.run_for(12.0)  # past the timing ring's 10 000 ticks
    first = controller.end_trial()
    controller.run_for(0.05)
    return [first]


def _truncated(controller: Controller, clock: VirtualClock) -> list[object]:
    """A trial past its capacity (1 s), with the recorded time asked on the way."""
    controller.run_for(0.1)
    controller.start_trial(PAPER_BEST, "long")
    seen: list[object] = []
    for seconds in (0.0, 0.001, 0.002, 0.3337, 0.5, 0.4, 0.3):
        controller.run_for(seconds)
        seen.append(controller.status().trial_recorded_s)
    return [controller.end_trial(), seen]


def _components(controller: Controller, clock: VirtualClock) -> list[object]:
    parts = [
        load_preset(name).as_dict()["component"][0]
        for name in ("crepitus-flexion-mid-range", "rigidity-lead-pipe")
    ]
    controller.run_for(0.1)
    controller.start_trial(render.from_dict({"component": parts}), "components")
    controller.run_for(4.0)
    return [controller.end_trial()]


def _two_interval(controller: Controller, clock: VirtualClock) -> list[object]:
    reference = StickSlipParams.from_symbols({"J": 0.01, "k_r": 100.0, "T_k": 0.15, "T_smax": 0.65})
    comparison = replace_smax(reference, 0.95)
    plan = TwoIntervalPlan(
        render.from_stick_slip(reference), render.from_stick_slip(comparison), 1.5, 0.5
    )
    controller.run_for(0.1)
    controller.start_trial(plan, "two")
    controller.run_for(4.0)
    return [controller.end_trial()]


def replace_smax(params: StickSlipParams, t_smax: float) -> StickSlipParams:
    symbols = {"J": params.inertia, "k_r": params.rotary_stiffness, "T_k": params.kinetic_torque}
    return StickSlipParams.from_symbols({**symbols, "T_smax": t_smax})


def _cut(controller: Controller, clock: VirtualClock) -> list[object]:
    """An e-stop cuts one trial; a host stall (stale, watchdog, catch-up cap) another."""
    controller.run_for(0.1)
    controller.start_trial(PAPER_BEST, "estop")
    controller.run_for(1.0)
    controller.estop()
    controller.run_for(0.2)
    first = controller.end_trial()
    controller.clear_estop()
    controller.run_for(0.1)
    controller.start_trial(PAPER_BEST, "stall")
    controller.run_for(1.0)
    clock.advance(0.035)  # past the 20 ms watchdog and the 15 ms stale limit, > catch-up cap
    controller.run_for(0.3)
    second = controller.end_trial()
    faults = controller.requests.faults
    controller.clear_faults()
    controller.run_for(0.2)
    controller.start_trial(PAPER_BEST, "after")
    controller.run_for(0.5)
    third = controller.end_trial()
    return [first, second, faults, third]


def _device_render(controller: Controller, clock: VirtualClock) -> list[object]:
    controller.run_for(0.05)
    controller.start_trial(PAPER_BEST, "device")
    controller.run_for(2.0)
    return [controller.end_trial()]


def scenario(name: str) -> dict[str, object]:
    clock = VirtualClock()
    if name == "calibration":
        device = LoggedDevice(
            clock, truth=KneeTruth(gear_friction=0.31, joint_zero=0.06, link_free=True)
        )
        profile = load_profile()
        device.open()
        try:
            result = calibrate(device, profile, SweepPlan(speed=0.5, low=-0.3, high=0.9), clock)
        finally:
            device.close()
        values = {f.name: getattr(result, f.name) for f in fields(result)}
        return {"result": values, "exchange": device.exchange}
    if name == "device_render":
        rendering = RenderingDevice(clock)
        out = _run(rendering, _device_render)
        out["exchange"] = [
            (tuple(s) if s is not None else None, tuple(c)) for s, c in rendering.log
        ]
        out["calls"] = rendering.calls
        return out
    if name == "truncated":
        return _run(SimulatedDevice(clock=clock), _truncated, ControlSettings(max_trial_s=1.0))
    bodies = {"host": _host, "components": _components, "two_interval": _two_interval,
              "cut": _cut}  # fmt: skip
    body = bodies[name]
    plain = _run(SimulatedDevice(clock=clock), body)
    logged_device = LoggedDevice(VirtualClock())
    logged = _run(logged_device, body)
    return {"plain": plain, "logged": logged, "exchange": logged_device.exchange}


SCENARIOS = (
    "host", "device_render", "two_interval", "components", "cut", "calibration", "truncated",
)  # fmt: skip


def differences(saved: Any, now: Any, where: str, out: list[str]) -> None:
    """Append to ``out`` where ``now`` differs from ``saved`` (at most a few per place)."""
    if len(out) > 40:
        return
    if isinstance(saved, dict) and isinstance(now, dict):
        if list(saved) != list(now):
            out.append(f"{where}: keys {list(saved)} → {list(now)}")
        for key in saved.keys() & now.keys():
            differences(saved[key], now[key], f"{where}.{key}", out)
        return
    if isinstance(saved, tuple) and isinstance(now, tuple):
        if len(saved) != len(now):
            out.append(f"{where}: length {len(saved)} → {len(now)}")
        for i, (a, b) in enumerate(zip(saved, now, strict=False)):
            if a != b:
                differences(a, b, f"{where}[{i}]", out)
                if len(out) > 40:
                    return
        return
    if saved != now:
        out.append(f"{where}: {saved!r:.120} → {now!r:.120}")


def _compiled() -> bool | None:
    """Whether this run used the compiled control path (None: a tree from before it)."""
    try:
        from backend import compiled
    except ImportError:
        return None
    return compiled.status().active


def main() -> None:
    names = ARGS.only.split(",") if ARGS.only else list(SCENARIOS)
    results = {name: canonical(scenario(name)) for name in names}
    if ARGS.save is not None:
        ARGS.save.write_bytes(pickle.dumps(results))
        print(f"saved {len(results)} scenarios to {ARGS.save} (compiled: {_compiled()})")
        return
    saved = pickle.loads(ARGS.compare.read_bytes())
    report: dict[str, dict[str, object]] = {}
    for name in names:
        found: list[str] = []
        differences(saved[name], results[name], name, found)
        report[name] = {"identical": not found, "differences": found[:12]}
    print(
        json.dumps(
            {"benchmark": "trace_parity", "compiled": _compiled(), "scenarios": report}, indent=2
        )
    )
    sys.exit(0 if all(r["identical"] for r in report.values()) else 1)


if __name__ == "__main__":
    main()
