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
* ``size``: ``arm-none-eabi-size`` of ``firmware/build/stm32f4/crepitus.elf``: flash
  (text + data) and RAM (data + bss + stack) in bytes (goal ≤ 64 KiB and ≤ 16 KiB).

Run: ``.venv/bin/python benchmarks/firmware.py`` (builds the firmware first).
"""

from __future__ import annotations

import json
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from backend.hardware.firmware_core import FIRMWARE_DIR, CModel
from backend.model import stick_slip
from backend.model.params import PAPER_BEST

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


def cortex_m4() -> dict[str, float | int]:
    elf = FIRMWARE_DIR / "build" / "bench" / "crepitus_bench.elf"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        process = subprocess.Popen(
            [
                "qemu-system-arm",
                "-M",
                "netduinoplus2",
                "-nographic",
                "-monitor",
                "none",
                "-icount",
                "shift=0",
                "-serial",
                f"file:{out}",
                "-kernel",
                str(elf),
            ],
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


def main() -> None:
    subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "all", "bench"], check=True)
    result: dict[str, object] = {}
    for label, dt in (("1kHz", 1e-3), ("10kHz", 1e-4)):
        c_ns = host_step_ns(dt)
        py_ns = python_step_ns(dt)
        result[f"host_step_ns_{label}"] = round(c_ns, 1)
        result[f"python_step_ns_{label}"] = round(py_ns, 1)
        result[f"speedup_{label}"] = round(py_ns / c_ns, 1)
    result["cortex_m4"] = cortex_m4()
    result["size"] = size()
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
