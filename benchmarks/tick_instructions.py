"""Instructions per control tick, counted by valgrind (callgrind): robust to the machine's load.

Three workloads, each in virtual time and each run for two tick counts (500 and 500 +
``--ticks``) so that start-up (imports, the device's opening) cancels out of the difference:

* ``device``: the simulated device alone, read and write at 1 kHz (the bench's device-alone).
* ``device_model``: the same, with the motion estimator and the host render model (the paper's
  crepitus) computing each command from the sample just read.
* ``trial``: the whole controller loop running a trial of the paper's model on the simulated
  device, the live stream subscribed (what ``loop.py --virtual-trial`` times).

Per tick: device = ``device``; model (stick-slip step + estimator) = ``device_model`` −
``device``; the rest of the loop = ``trial`` − ``device_model``. Prints JSON, for this checkout
and, with ``--baseline CHECKOUT``, for that one too (each in its own process, its own code).

    .venv/bin/python benchmarks/tick_instructions.py [--baseline /path/to/main] [--ticks 10000]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODES = ("device", "device_model", "trial")
WARM_TICKS = 200
#: Ticks of the shorter run; the longer runs ``--ticks`` more.
SHORT_TICKS = 500


def workload(mode: str, ticks: int) -> None:
    """Run ``mode`` for ``ticks`` ticks after a warm-up (in this process, this tree)."""
    from backend.clock import VirtualClock
    from backend.control import Controller, ControlSettings
    from backend.control.assembly import actuator_for
    from backend.control.update import HostRender, Measured
    from backend.hardware.device import Command
    from backend.hardware.sim_device import SimulatedDevice
    from backend.model import render
    from backend.model.estimator import MotionEstimator
    from backend.model.params import PAPER_BEST

    clock = VirtualClock()
    if mode == "trial":
        controller = Controller(SimulatedDevice(clock=clock), ControlSettings(), clock=clock)
        controller.start(thread=False)
        live = controller.subscribe(max_batches=100_000)
        controller.step(WARM_TICKS)
        controller.start_trial(PAPER_BEST, "ticks")
        controller.step(ticks)
        controller.end_trial()
        controller.stop()
        live.poll(0.0)
        return
    device = SimulatedDevice(clock=clock)
    device.open()
    model = mode == "device_model"
    profile = device.profile
    model_only = render.from_stick_slip(PAPER_BEST)
    host = HostRender(model_only, actuator_for(profile, None), profile.motor_sign)
    estimator = MotionEstimator(50.0, 20.0)
    last_us = -1
    for seq in range(1, WARM_TICKS + ticks + 1):
        clock.advance(0.001)
        sample = device.read_sample()
        assert sample is not None
        if model:
            dt = (sample.device_time_us - last_us) * 1e-6 if last_us >= 0 else 0.0
            last_us = sample.device_time_us
            velocity, acceleration = estimator.update(sample.joint_angle, dt)
            measured = Measured(0.0, 0.0, sample.joint_angle, velocity, acceleration, True, sample)
            current = host.update(measured, 0.001)[0]
        else:
            current = 0.1 if sample.joint_angle < 0.75 else -0.1
        device.write_command(Command(seq, current, enable=True, estop=False))
    device.close()


def count(tree: Path, mode: str, ticks: int) -> int:
    """Instructions callgrind counts for one run of ``mode`` of ``tree``'s code."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        command = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"]
        command += [sys.executable, str(ROOT / "benchmarks" / "tick_instructions.py")]
        command += ["--run", mode, "--ticks", str(ticks), "--tree", str(tree)]
        env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
        env["PYTHONHASHSEED"] = "0"  # the same run, instruction for instruction
        subprocess.run(command, cwd=tree, env=env, check=True, capture_output=True)
        match = re.search(r"^summary:\s+(\d+)", out.read_text(), re.MULTILINE)
        if match is None:
            raise SystemExit(f"no summary line in {out}")
        return int(match.group(1))


def per_tick(tree: Path, ticks: int, modes: tuple[str, ...] = MODES) -> dict[str, float]:
    """Instructions per tick of each mode, and by part (all modes measured)."""
    each = {}
    for mode in modes:
        short, long = count(tree, mode, SHORT_TICKS), count(tree, mode, SHORT_TICKS + ticks)
        each[mode] = (long - short) / ticks
    if modes != MODES:
        return {mode: round(value) for mode, value in each.items()}
    return {
        "trial": round(each["trial"]),
        "device": round(each["device"]),
        "model": round(each["device_model"] - each["device"]),
        "loop_rest": round(each["trial"] - each["device_model"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000, help="ticks measured")
    parser.add_argument("--baseline", type=Path, default=None, metavar="CHECKOUT")
    parser.add_argument("--only", default=None, help="comma-separated modes (no parts then)")
    parser.add_argument("--run", choices=MODES, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--tree", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.run is not None:
        sys.path.insert(0, str(args.tree.resolve()))
        workload(args.run, args.ticks)
        return
    modes = tuple(args.only.split(",")) if args.only else MODES
    result: dict[str, object] = {"ticks": args.ticks, "this": per_tick(ROOT, args.ticks, modes)}
    if args.baseline is not None:
        base = per_tick(args.baseline.resolve(), args.ticks, modes)
        result["baseline"] = base
        this = result["this"]
        assert isinstance(this, dict)
        result["ratio"] = {k: round(this[k] / base[k], 3) for k in base if base[k]}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
