"""Benchmark of the C firmware core. Prints one JSON object.

* ``host_step_ns``: median nanoseconds per model step of the C core through its host port
  (batches of 10⁵ steps, constant velocity, paper's best combination, at 1 kHz and 10 kHz),
  beside ``python_step_ns``, the Python model's step measured in the same run, and their ratio
  (goal ≥ 20×).
* ``cortex_m4``: instructions per firmware tick (estimator, model, actuator chain, safety, the
  1 kHz sample's encoding) counted in QEMU with ``-icount shift=0`` (one instruction per
  virtual ns, read from SysTick at 168 MHz) over 20 000 ticks at 10 kHz of a crepitus trace
  (the test plant's hand-like sine, paper's best combination, rendering on); worst and median,
  converted to µs at 168 MHz assuming one instruction per cycle, and the fastest tick rate that
  keeps the worst step under 10 % of the period (goal: worst < 10 µs, so 10 kHz keeps 90 %
  headroom).
* ``cortex_m4_largest_preset``: the same count with the firmware rendering each preset of
  ``presets/``, uploaded as RENDER_MODEL parts compiled into the benchmark ELF (``make -C
  firmware bench-model``): worst and median instructions per preset, and for the largest (most
  instructions in its worst tick) the full report and its ratio to the crepitus-only tick of
  the same run.
* ``size``: ``arm-none-eabi-size`` of ``firmware/build/stm32f4/crepitus.elf``: flash
  (text + data) and RAM (data + bss + stack) in bytes (goal ≤ 64 KiB and ≤ 16 KiB).
* ``cut_trials``: a simulated session of ``--trials`` trials (54 by default: the paper's 27
  combinations twice, shuffled) through the emulator (``ProcessController("emulator")``, the
  server's default set-up, shipped settings: 15 ms stale limit, 20 ms watchdog, 250 ms render
  watchdog), once rendered on the device (``renderer="auto"``) and once on the host
  (``renderer="host"``), while the server process runs ``benchmarks/loop.py``'s CPU load (a
  CPU-bound thread and a JSON-encoding live consumer) plus two CPU-bound processes, as
  ``benchmarks/loop.py --cut-trials`` does. Trials are
  short, ``--trial-seconds`` (2 s by default), to bound the run to a few minutes (54 × 2 × 2 s
  of trials plus start-ups: about 4 minutes); the two renderers alternate in halves of the
  session (device, host, device, host) so the machine's drifting load hits both. Counts the
  trials cut by a fault (goal 0 with device rendering) and their reasons.

  ``--device pty`` runs ``crepitus emulate`` in its own process instead, as the MCU is its own
  chip: with ``emulator`` a stall of the whole controller process also stalls the emulated MCU.

Run: ``.venv/bin/python benchmarks/firmware.py [--part all|core|cut-trials] [--trials N]
[--trial-seconds S] [--device emulator|pty]`` (builds the firmware first).
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.synthetic import PAPER_LEVELS, PAPER_ROTARY_STIFFNESS  # noqa: E402
from backend.cli.emulate import qemu_command  # noqa: E402
from backend.control import ControllerError, ControlSettings  # noqa: E402
from backend.control.process import ProcessController  # noqa: E402
from backend.hardware.component_encoding import model_parts  # noqa: E402
from backend.hardware.firmware_core import FIRMWARE_DIR, CModel  # noqa: E402
from backend.model import stick_slip  # noqa: E402
from backend.model.params import PAPER_BEST, StickSlipParams  # noqa: E402
from backend.study.presets import load_preset, preset_names  # noqa: E402
from benchmarks.loop import (  # noqa: E402
    cpu_load,
    start_emulator,
    stop_emulator,
    websocket_like_consumer,
)

REPEATS = 7
STEPS = 100_000
PYTHON_STEPS = 20_000
CORE_HZ = 168e6


def host_step_ns(dt: float) -> float:
    t = np.arange(1, STEPS + 1) * dt
    phi, v, a = 1.0 * t, np.ones(STEPS), np.zeros(STEPS)
    samples = []
    for _ in range(REPEATS):
        model = CModel(PAPER_BEST)
        t0 = time.perf_counter_ns()
        model.run(phi, v, a, dt, events_cap=1)
        samples.append((time.perf_counter_ns() - t0) / STEPS)
    return statistics.median(samples)


def python_step_ns(dt: float) -> float:
    samples = []
    step = stick_slip.step
    for _ in range(REPEATS):
        state = stick_slip.initial_state(0.0, 1.0)
        t0 = time.perf_counter_ns()
        for i in range(1, PYTHON_STEPS + 1):
            state, _ = step(PAPER_BEST, state, i * dt, 1.0, 0.0, dt)
        samples.append((time.perf_counter_ns() - t0) / PYTHON_STEPS)
    return statistics.median(samples)


def cortex_m4(elf: Path | None = None) -> dict[str, float | int]:
    elf = elf if elf is not None else FIRMWARE_DIR / "build" / "bench" / "crepitus_bench.elf"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        process = subprocess.Popen(
            qemu_command(elf, f"file:{out}", "-icount", "shift=0"),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                text = out.read_text() if out.exists() else ""
                if text.endswith("}\n"):
                    break
                time.sleep(0.2)
            else:
                raise RuntimeError("the benchmark firmware printed nothing within 120 s")
        finally:
            process.kill()
            process.wait()
    report = json.loads(text)
    per_instruction = report["systick_hz"] / 1e9  # SysTick counts per virtual ns
    worst = report["worst_counts"] / per_instruction
    median = report["median_counts"] / per_instruction
    worst_us = worst / CORE_HZ * 1e6
    return {
        "ticks": report["ticks"],
        "worst_instructions": round(worst),
        "median_instructions": round(median),
        "worst_us_at_168mhz": round(worst_us, 2),
        "median_us_at_168mhz": round(median / CORE_HZ * 1e6, 2),
        "max_rate_hz_with_90pct_headroom": round(1e6 / (10 * worst_us)),
        "slip_events": report["slip_events"],
        "faults": report["faults"],
        "components": report.get("components", 1),
    }


def _c_float(value: float) -> str:
    return float(np.float32(value)).hex() + "f"


def _bench_model_elf(name: str) -> Path:
    """Build the benchmark ELF rendering preset ``name`` (its RENDER_MODEL parts compiled in)."""
    parts = model_parts(load_preset(name), 1000.0)
    rows = []
    for seq, part in enumerate(parts, start=1):
        values = ", ".join(_c_float(v) for v in part.values) or "0"
        rows.append(
            f"    {{{seq}u, {part.op}u, {part.component}u, {part.kind}u, {part.offset}u, "
            f"{len(part.values)}u, {{{values}}}}},"
        )
    header = FIRMWARE_DIR / "build" / "bench_model" / "bench_model.h"
    header.parent.mkdir(parents=True, exist_ok=True)
    text = (
        f"/* {name}: written by benchmarks/firmware.py */\n"
        f"#define CR_BENCH_PARTS {len(parts)}u\n"
        "static const cr_msg_render_model cr_bench_parts[CR_BENCH_PARTS] = {\n"
        + "\n".join(rows)
        + "\n};\n"
    )
    if not header.exists() or header.read_text() != text:
        header.write_text(text)
    subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "bench-model"], check=True)
    return FIRMWARE_DIR / "build" / "bench_model" / "crepitus_bench.elf"


def cortex_m4_largest_preset(crepitus_only: dict[str, float | int]) -> dict[str, object]:
    """The Cortex-M4 tick rendering each preset (instruction counts are deterministic under
    ``-icount``); the largest is the one with the most instructions in its worst tick."""
    ticks = {}
    for name in preset_names():
        m4 = cortex_m4(_bench_model_elf(name))
        if m4["components"] != len(load_preset(name).components) or m4["faults"]:
            raise RuntimeError(f"the benchmark firmware did not render {name}: {m4}")
        ticks[name] = m4
    largest = max(ticks, key=lambda name: ticks[name]["worst_instructions"])
    m4 = ticks[largest]
    return {
        "preset": largest,
        "worst_median_instructions": {
            name: [t["worst_instructions"], t["median_instructions"]] for name, t in ticks.items()
        },
        **m4,
        "worst_ratio_to_crepitus_only": round(
            float(m4["worst_instructions"]) / float(crepitus_only["worst_instructions"]), 2
        ),
        "median_ratio_to_crepitus_only": round(
            float(m4["median_instructions"]) / float(crepitus_only["median_instructions"]), 2
        ),
    }


def size() -> dict[str, int]:
    elf = FIRMWARE_DIR / "build" / "stm32f4" / "crepitus.elf"
    output = subprocess.run(
        ["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    sections = {m[0]: int(m[1]) for m in re.findall(r"^(\.\S+)\s+(\d+)", output, re.M)}
    flash = sum(sections.get(name, 0) for name in (".isr_vector", ".text", ".ARM.exidx", ".data"))
    ram = sum(sections.get(name, 0) for name in (".data", ".bss", ".stack"))
    return {"flash_bytes": flash, "ram_bytes": ram, "stack_bytes": sections.get(".stack", 0)}


def session(trials: int, seed: int = 11) -> list[StickSlipParams]:
    """The paper's 27 combinations (T_k × T_smax × J, k_r = 100 N·m/rad), repeated and
    shuffled to ``trials`` trials."""
    combos = [
        StickSlipParams(
            inertia=j,
            rotary_stiffness=PAPER_ROTARY_STIFFNESS,
            kinetic_torque=t_k,
            max_static_torque=t_smax,
        )
        for t_k, t_smax, j in itertools.product(
            PAPER_LEVELS["T_k"], PAPER_LEVELS["T_smax"], PAPER_LEVELS["J"]
        )
    ]
    order = [combos[i % len(combos)] for i in range(trials)]
    random.Random(seed).shuffle(order)
    return order


def _start(controller: ProcessController, params: StickSlipParams, key: str) -> str | None:
    """Start a trial (clearing the previous trial's faults first); the refusal, or None."""
    error = "not tried"
    for _ in range(5):
        controller.clear_faults()
        time.sleep(0.02)
        try:
            controller.start_trial(params, key)
        except ControllerError as refused:
            error = str(refused)
            continue
        return None
    return error


#: Attempts at starting a controller process: under the benchmark's CPU load a spawn and its
#: imports can outlast the process controller's 10 s reply timeout. Retries are reported.
START_ATTEMPTS = 3


def _start_controller(spec: str, renderer: str, retries: list[str]) -> ProcessController:
    """A started controller process; each failed start-up is stopped and logged in ``retries``."""
    for attempt in range(START_ATTEMPTS):
        controller = ProcessController(spec, ControlSettings(renderer=renderer))
        try:
            controller.start()
        except ControllerError as error:
            controller.stop()
            if attempt == START_ATTEMPTS - 1:
                raise
            retries.append(f"{renderer}: {error}")
            continue
        return controller
    raise AssertionError("unreachable")


def _cut_trials_block(
    renderer: str,
    block: list[StickSlipParams],
    trial_s: float,
    device: str,
    retries: list[str],
) -> list[dict[str, object]]:
    """Back-to-back trials of ``block`` on one controller process; one row per trial.

    ``device`` ``"emulator"``: the emulator as a thread of the controller process (the
    server's ``--device emulator``); ``"pty"``: ``crepitus emulate`` in its own process, as the
    MCU is its own chip (``--device serial:PATH``).
    """
    emulator = None
    spec = "emulator"
    if device == "pty":
        emulator, path = start_emulator()
        spec = f"serial:{path}"
    try:
        controller = _start_controller(spec, renderer, retries)
    except BaseException:
        if emulator is not None:
            stop_emulator(emulator)
        raise
    stop = threading.Event()
    consumed: dict[str, int] = {}
    consumer = threading.Thread(
        target=websocket_like_consumer, args=(controller, stop, consumed), daemon=True
    )
    consumer.start()
    rows: list[dict[str, object]] = []
    try:
        for i, params in enumerate(block):
            refusal = _start(controller, params, f"{renderer}-{i}")
            if refusal is not None:
                rows.append({"renderer": renderer, "started": False, "refusal": refusal})
                continue
            time.sleep(trial_s)
            recording = controller.end_trial()
            faults = controller.status().faults
            rows.append(
                {
                    "renderer": recording.renderer,
                    "started": True,
                    "cut": faults[0].split(":")[0] if faults else None,
                    "longest_gap_ms": float(recording.quality["longest_gap_ms"]),
                    "new_sample_fraction": float(recording.quality["new_sample_fraction"]),
                }
            )
    finally:
        stop.set()
        consumer.join(timeout=2)
        controller.stop()
        if emulator is not None:
            stop_emulator(emulator)
    return rows


def _cut_summary(rows: list[dict[str, object]]) -> dict[str, object]:
    started = [r for r in rows if r["started"]]
    reasons = [str(r["cut"]) for r in started if r["cut"] is not None]
    gaps = [float(r["longest_gap_ms"]) for r in started]  # type: ignore[arg-type]
    return {
        "trials": len(rows),
        "started": len(started),
        "not_started": [r["refusal"] for r in rows if not r["started"]],
        "cut": len(reasons),
        "cut_reasons": {reason: reasons.count(reason) for reason in sorted(set(reasons))},
        "renderers_recorded": sorted({str(r["renderer"]) for r in started}),
        "longest_gap_ms_median": round(statistics.median(gaps), 2) if gaps else None,
        "longest_gap_ms_max": round(max(gaps), 2) if gaps else None,
    }


def cut_trials(trials: int, trial_s: float, device: str = "emulator") -> dict[str, object]:
    """The session rendered on the device and on the host under load; the trials cut."""
    order = session(trials)
    halves = [order[: trials // 2], order[trials // 2 :]]
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    stop = threading.Event()
    load = threading.Thread(target=cpu_load, args=(stop,), daemon=True)
    load.start()
    rows: dict[str, list[dict[str, object]]] = {"auto": [], "host": []}
    retries: list[str] = []
    started = time.monotonic()
    try:
        # Blocks alternate: device, host, device, host (each renderer gets the whole session).
        for half in halves:
            for renderer in ("auto", "host"):
                rows[renderer] += _cut_trials_block(renderer, half, trial_s, device, retries)
    finally:
        stop.set()
        load.join(timeout=2)
        for hog in hogs:
            hog.kill()
            hog.wait()
    return {
        "device": device,
        "trials_per_renderer": trials,
        "trial_seconds": trial_s,
        "load": "benchmarks/loop.py's cpu_load thread and websocket_like_consumer in this "
        "process, 2 CPU-bound processes",
        "device_rendering": _cut_summary(rows["auto"]),
        "host_rendering": _cut_summary(rows["host"]),
        "controller_start_retries": retries,
        "wall_seconds": round(time.monotonic() - started, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--part",
        choices=("all", "core", "cut-trials"),
        default="all",
        help="core: step cost and size; cut-trials: the session under load (default: both)",
    )
    parser.add_argument("--trials", type=int, default=54, help="trials per renderer (54)")
    parser.add_argument(
        "--trial-seconds", type=float, default=2.0, help="length of each trial [s] (2)"
    )
    parser.add_argument(
        "--device",
        choices=("emulator", "pty"),
        default="emulator",
        help="cut trials through the emulator in the controller process (default) or "
        "`crepitus emulate` in its own process",
    )
    args = parser.parse_args()
    if args.trials < 2 or not args.trial_seconds > 0:
        parser.error("--trials must be ≥ 2 and --trial-seconds > 0")
    subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "all", "bench"], check=True)
    result: dict[str, object] = {}
    if args.part in ("all", "core"):
        for label, dt in (("1kHz", 1e-3), ("10kHz", 1e-4)):
            c_ns = host_step_ns(dt)
            py_ns = python_step_ns(dt)
            result[f"host_step_ns_{label}"] = round(c_ns, 1)
            result[f"python_step_ns_{label}"] = round(py_ns, 1)
            result[f"speedup_{label}"] = round(py_ns / c_ns, 1)
        crepitus_tick = cortex_m4()
        result["cortex_m4"] = crepitus_tick
        result["cortex_m4_largest_preset"] = cortex_m4_largest_preset(crepitus_tick)
        result["size"] = size()
    if args.part in ("all", "cut-trials"):
        result["cut_trials"] = cut_trials(args.trials, args.trial_seconds, args.device)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
