"""Timing of the 1 kHz controller loop against the firmware emulator over a real pty.

The emulator runs as its own process (``crepitus emulate``), as the MCU would be its own chip.
For each configuration the controller runs a crepitus trial for ``--seconds`` while a load runs
in the same process: a CPU-bound Python thread (holds the GIL) and a WebSocket-like consumer
that polls the live stream and JSON-encodes every batch. A bare reference loop (the same
DeadlineScheduler, no work, no load, same scheduling policy) is measured in the same run.

Prints JSON: per configuration the lateness p50/p99/p99.9/max [ms], overruns, loop rate, the
sample-to-command latency through the pty measured by the emulator (median, p99 [µs]), and the
ratio of controller p99 to reference p99 (target ≤ 1.5). Sample-to-command target: median
within one period + 0.2 ms.

    .venv/bin/python benchmarks/loop.py [--seconds 4]

``--cut-trials SECONDS`` measures instead how often trials are cut by faults (issue 9 item 14):
the server's default set-up (the ``emulator`` device in the controller process), the shipped
15 ms stale-sample limit, back-to-back 3 s trials for SECONDS each, with the load above in the
server process plus two CPU-bound processes (a loaded lab PC). Before: only the loop thread
of the controller process is SCHED_FIFO; after: its helper threads too (serial reader,
emulator, forwarder). Prints the cut trials per hour of trial time, the cut reasons and the
longest sample gap per trial (JSON).

    .venv/bin/python benchmarks/loop.py --cut-trials 60

``--virtual-trial SECONDS`` times instead a whole trial in virtual time (issue 10): the
controller, the simulated device and the stick-slip model on a
:class:`~backend.clock.VirtualClock`, as ``tests/control/test_virtual_time.py`` runs them, for a
trial of SECONDS (60 in the issue; target: well under 1 s of wall time). Measured in the same
run, interleaved with it: the simulated device alone (read and write at 1 kHz for the same
virtual time), and a fixed pure-Python workload as the machine's speed of the moment. Prints the
median wall seconds of each (and the trial's CPU seconds, which the machine's load changes
least) and the trial's ratio to the reference (JSON).

    .venv/bin/python benchmarks/loop.py --virtual-trial 60

With ``--baseline CHECKOUT`` (another checkout of the lab, e.g. the previous version, with its
host library built) each repeat runs this checkout's trial and the baseline's, each in a fresh
process of its own benchmark, alternately; prints both medians (CPU and wall), their ratio and
each run's reference (target: a median of at most 0.5 s of CPU for the 60 s trial).

    .venv/bin/python benchmarks/loop.py --virtual-trial 60 --repeat 5 --baseline /path/to/main

``--pure-baseline`` instead takes this checkout's sources as the baseline
(``CREPITUS_PURE_PYTHON=1``: the loop not compiled, ``backend/compiled.py``); each run's JSON
says whether it ran compiled.

    .venv/bin/python benchmarks/loop.py --virtual-trial 60 --repeat 5 --pure-baseline

The same trial's instructions per tick, by part and robust to the machine's load, are counted
by ``benchmarks/tick_instructions.py`` (callgrind); ``benchmarks/trace_parity.py`` checks that
a change of the hot path leaves every trace, live batch and device exchange bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from backend import compiled  # noqa: E402
from backend.clock import VirtualClock  # noqa: E402
from backend.compiled import PURE_ENV  # noqa: E402
from backend.control import (  # noqa: E402
    Controller,
    ControllerError,
    ControllerStatus,
    ControlSettings,
)
from backend.control.process import ProcessController  # noqa: E402
from backend.control.scheduler import DeadlineScheduler  # noqa: E402
from backend.control.timing import TimingSnapshot  # noqa: E402
from backend.hardware.device import Command  # noqa: E402
from backend.hardware.profile import load_profile  # noqa: E402
from backend.hardware.realtime import realtime_section  # noqa: E402
from backend.hardware.serial_device import SerialDevice  # noqa: E402
from backend.hardware.sim_device import SimulatedDevice  # noqa: E402
from backend.model.params import PAPER_BEST  # noqa: E402

PERIOD_S = 0.001


@dataclass(frozen=True)
class Config:
    name: str
    switch_interval_s: float | None
    realtime_priority: int | None
    load: bool = True
    process: bool = False


CONFIGS = (
    Config("thread_default_gil_no_rt", None, None),
    Config("thread_switch_0.5ms_no_rt", 0.0005, None),
    Config("thread_switch_0.5ms_rt", 0.0005, 60),
    Config("thread_switch_0.1ms_rt", 0.0001, 60),
    Config("process_rt", 0.0005, 60, process=True),
    Config("process_rt_0.1ms", 0.0001, 60, process=True),
    Config("thread_rt_no_load", 0.0005, 60, load=False),
)


def lateness_stats(lateness_s: np.ndarray, overruns: int) -> dict[str, float]:
    ms = lateness_s * 1e3
    p50, p99, p999 = np.percentile(ms, [50, 99, 99.9])
    return {
        "lateness_p50_ms": round(float(p50), 4),
        "lateness_p99_ms": round(float(p99), 4),
        "lateness_p999_ms": round(float(p999), 4),
        "lateness_max_ms": round(float(ms.max()), 4),
        "overruns": overruns,
        "ticks": len(ms),
    }


def reference_loop(seconds: float, priority: int | None) -> dict[str, float]:
    """The same scheduler with no work and no load."""
    with realtime_section(priority):
        scheduler = DeadlineScheduler(PERIOD_S)
        n = round(seconds / PERIOD_S)
        lateness = np.zeros(n)
        overruns = 0
        scheduler.start()
        for i in range(n):
            tick = scheduler.wait()
            lateness[i] = tick.lateness
            overruns += tick.skipped
    return lateness_stats(lateness, overruns)


def start_emulator() -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-m", "backend.cli", "emulate"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    path = proc.stdout.readline().strip()
    if not path.startswith("/dev/"):
        proc.kill()
        raise SystemExit(f"emulator did not print a pty path, got {path!r}")
    return proc, path


def stop_emulator(proc: subprocess.Popen[str]) -> dict[str, object]:
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # faulthandler prints every thread's stack
        _, err = proc.communicate(timeout=10)
        print(f"emulator did not stop on SIGTERM; its stacks:\n{err[-4000:]}", file=sys.stderr)
        return {"error": "emulator did not stop on SIGTERM"}
    for line in reversed(err.splitlines()):
        if line.startswith("{"):
            summary: dict[str, object] = json.loads(line)
            return summary
    return {}


def cpu_load(stop: threading.Event) -> None:
    while not stop.is_set():
        sum(i * i for i in range(20_000))


def websocket_like_consumer(
    controller: Controller | ProcessController, stop: threading.Event, out: dict[str, int]
) -> None:
    subscription = controller.subscribe(max_batches=8)
    received = 0
    while not stop.is_set():
        batch = subscription.poll(0.05)
        if batch:
            payload = json.dumps([sample._asdict() for sample in batch])
            received += len(batch)
            out["bytes"] = out.get("bytes", 0) + len(payload)
    out["received"] = received
    out["dropped"] = subscription.dropped
    subscription.close()


def start_trial_retrying(controller: Controller | ProcessController, attempts: int = 20) -> bool:
    for _ in range(attempts):
        controller.clear_faults()
        time.sleep(0.02)
        try:
            controller.start_trial(PAPER_BEST, "bench")
        except ControllerError:
            continue
        return True
    return False


def _run_result(
    config: Config,
    default_interval: float,
    realtime: bool,
    snapshot: TimingSnapshot,
    status: ControllerStatus,
    emulator: dict[str, object],
) -> dict[str, object]:
    """One run's numbers (JSON-ready)."""
    return {
        "process": config.process,
        "switch_interval_s": config.switch_interval_s or default_interval,
        "realtime_requested": config.realtime_priority is not None,
        "realtime_granted": realtime,
        "load": config.load,
        "lateness_p50_ms": round(snapshot.lateness_p50_ms, 4),
        "lateness_p99_ms": round(snapshot.lateness_p99_ms, 4),
        "lateness_p999_ms": round(snapshot.lateness_p999_ms, 4),
        "lateness_max_ms": round(snapshot.lateness_max_ms, 4),
        "overruns": snapshot.overruns,
        "ticks": snapshot.ticks,
        "loop_rate_hz": round(snapshot.loop_rate_hz, 1),
        "faults": list(status.faults),
        "sample_to_command_median_us": emulator.get("sample_to_command_median_us"),
        "sample_to_command_p99_us": emulator.get("sample_to_command_p99_us"),
        "emulator_late_ticks": emulator.get("late_ticks"),
    }


def run_config(config: Config, seconds: float) -> dict[str, object]:
    proc, path = start_emulator()
    settings = ControlSettings(
        switch_interval_s=config.switch_interval_s,
        realtime_priority=config.realtime_priority,
        stale_sample_ms=50.0,
    )
    controller: Controller | ProcessController
    if config.process:
        controller = ProcessController(f"serial:{path}", settings)
    else:
        controller = Controller(SerialDevice(path, load_profile()), settings)
    default_interval = sys.getswitchinterval()
    if config.process and config.switch_interval_s is not None:
        sys.setswitchinterval(config.switch_interval_s)  # the parent's too, as in-process
    stop = threading.Event()
    consumer_out: dict[str, int] = {}
    threads: list[threading.Thread] = []
    rows = 0
    trial_started = False
    try:
        controller.start()
        if config.load:
            threads = [
                threading.Thread(target=cpu_load, args=(stop,), daemon=True),
                threading.Thread(
                    target=websocket_like_consumer,
                    args=(controller, stop, consumer_out),
                    daemon=True,
                ),
            ]
            for thread in threads:
                thread.start()
        time.sleep(0.3)
        trial_started = start_trial_retrying(controller)
        time.sleep(seconds)
        if trial_started:
            rows = len(controller.end_trial())
        snapshot = controller.timing_snapshot()
        status = controller.status()
        realtime = controller.realtime
    finally:
        stop.set()
        for thread in threads:
            thread.join(timeout=2)
        controller.stop()
        sys.setswitchinterval(default_interval)
        emulator = stop_emulator(proc)
    return _run_result(config, default_interval, realtime, snapshot, status, emulator) | {
        "trial_started": trial_started,
        "trial_rows": rows,
        "consumer": consumer_out,
    }


def _cut_trials_run(seconds: float, realtime_helpers: bool) -> dict[str, object]:
    """Back-to-back 3 s trials on the controller process under load; what cut them."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    stop = threading.Event()
    controller = ProcessController("emulator", ControlSettings(), realtime_helpers=realtime_helpers)
    consumer_out: dict[str, int] = {}
    threads = [
        threading.Thread(target=cpu_load, args=(stop,), daemon=True),
        threading.Thread(
            target=websocket_like_consumer, args=(controller, stop, consumer_out), daemon=True
        ),
    ]
    reasons: list[str] = []
    gaps: list[float] = []
    fractions: list[float] = []
    trial_s = 0.0
    try:
        controller.start()
        for thread in threads:
            thread.start()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if not start_trial_retrying(controller):
                continue
            started = time.monotonic()
            time.sleep(3.0)
            recording = controller.end_trial()
            trial_s += time.monotonic() - started
            gaps.append(float(recording.quality["longest_gap_ms"]))
            fractions.append(float(recording.quality["new_sample_fraction"]))
            faults = controller.status().faults
            if faults:
                reasons.append(faults[0].split(":")[0])
    finally:
        stop.set()
        for thread in threads:
            thread.join(timeout=2)
        controller.stop()
        for hog in hogs:
            hog.kill()
            hog.wait()
    hours = trial_s / 3600.0
    return {
        "realtime_helpers": realtime_helpers,
        "trials": len(gaps),
        "cut": len(reasons),
        "cut_per_hour": round(len(reasons) / hours, 1) if hours else None,
        "cut_reasons": {reason: reasons.count(reason) for reason in sorted(set(reasons))},
        "longest_gap_ms_median": _median(gaps) if gaps else None,
        "longest_gap_ms_max": round(max(gaps), 3) if gaps else None,
        "new_sample_fraction_median": _median(fractions) if fractions else None,
        "trial_seconds": round(trial_s, 1),
    }


def cut_trials(seconds: float) -> dict[str, object]:
    """Before and after, interleaved in halves so the machine's drifting load hits both."""
    half = seconds / 2.0
    runs = [
        _cut_trials_run(half, False),
        _cut_trials_run(half, True),
        _cut_trials_run(half, False),
        _cut_trials_run(half, True),
    ]

    def merged(flag: bool) -> dict[str, object]:
        mine = [r for r in runs if r["realtime_helpers"] is flag]
        cut = sum(int(r["cut"]) for r in mine)  # type: ignore[call-overload]
        hours = sum(float(r["trial_seconds"]) for r in mine) / 3600.0  # type: ignore[arg-type]
        return {
            "cut": cut,
            "trials": sum(int(r["trials"]) for r in mine),  # type: ignore[call-overload]
            "cut_per_hour": round(cut / hours, 1) if hours else None,
            "runs": mine,
        }

    return {
        "stale_sample_ms": ControlSettings().stale_sample_ms,
        "before_helpers_normal_priority": merged(False),
        "after_helpers_sched_fifo": merged(True),
    }


def _virtual_trial_s(seconds: float) -> tuple[float, float]:
    """Wall and CPU seconds of one trial of ``seconds`` in virtual time (live stream
    subscribed). The CPU time is what a loaded machine changes least."""
    clock = VirtualClock()
    controller = Controller(SimulatedDevice(clock=clock), ControlSettings(), clock=clock)
    started = time.perf_counter()
    cpu_started = time.process_time()
    controller.start(thread=False)
    live = controller.subscribe(max_batches=100_000)
    try:
        controller.run_for(0.1)
        controller.start_trial(PAPER_BEST, "bench")
        controller.run_for(seconds)
        rows = len(controller.end_trial())
    finally:
        controller.stop()
    elapsed = time.perf_counter() - started
    cpu = time.process_time() - cpu_started
    live.poll(0.0)
    if rows != round(seconds / PERIOD_S):
        raise SystemExit(f"the virtual trial recorded {rows} rows, not {seconds / PERIOD_S:.0f}")
    return elapsed, cpu


def _virtual_device_s(seconds: float) -> float:
    """Wall seconds of the simulated device alone: a read and a write per 1 ms of virtual time."""
    clock = VirtualClock()
    device = SimulatedDevice(clock=clock)
    device.open()
    started = time.perf_counter()
    for seq in range(1, round(seconds / PERIOD_S) + 1):
        clock.advance(PERIOD_S)
        sample = device.read_sample()
        current = 0.1 if sample is not None and sample.joint_angle < 0.75 else -0.1
        device.write_command(Command(seq, current, enable=True, estop=False))
    elapsed = time.perf_counter() - started
    device.close()
    return elapsed


def _python_reference_s() -> float:
    """A fixed pure-Python workload (calls, attributes, float arithmetic): the machine's speed."""

    class Body:
        def __init__(self) -> None:
            self.q = 0.0
            self.v = 0.0

        def step(self, force: float, h: float) -> None:
            self.v += h * (force - 0.3 * self.v - self.q)
            self.q += h * self.v

    body = Body()
    started = time.perf_counter()
    for i in range(200_000):
        body.step(1.0 if i % 2000 < 1000 else -1.0, 0.001)
    return time.perf_counter() - started


def virtual_trial(seconds: float, repeat: int) -> dict[str, object]:
    """The virtual-time trial, the device alone and the reference, interleaved ``repeat`` times."""
    trial, trial_cpu, device, reference = [], [], [], []
    for _ in range(repeat):
        reference.append(_python_reference_s())
        wall, cpu = _virtual_trial_s(seconds)
        trial.append(wall)
        trial_cpu.append(cpu)
        device.append(_virtual_device_s(seconds))
    return {
        "virtual_seconds": seconds,
        "repeat": repeat,
        "compiled": compiled.status().active,
        "target_wall_s": "well under 1",
        "trial_wall_s_median": _median(trial),
        "trial_cpu_s_median": _median(trial_cpu),
        "device_alone_wall_s_median": _median(device),
        "reference_wall_s_median": _median(reference),
        "ratio_trial_to_reference": round(float(np.median(trial) / np.median(reference)), 2),
        "device_share_of_trial": round(float(np.median(device) / np.median(trial)), 2),
        "trial_wall_s_each": [round(t, 3) for t in trial],
    }


def _trial_in_process(tree: Path, seconds: float, pure: bool = False) -> dict[str, object]:
    """One repeat of ``--virtual-trial`` by the benchmark of checkout ``tree``, in a fresh
    process (its own code and host library: ``tree`` may be the previous version); with
    ``pure``, from the sources even where the compiled control path is built."""
    command = [sys.executable, str(tree / "benchmarks" / "loop.py")]
    command += ["--virtual-trial", str(seconds), "--repeat", "1"]
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop(PURE_ENV, None)
    if pure:
        env[PURE_ENV] = "1"
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, check=True)
    result: dict[str, object] = json.loads(done.stdout)
    return result


def virtual_trial_against(seconds: float, repeat: int, baseline: Path | None) -> dict[str, object]:
    """The virtual-time trial of this checkout and of ``baseline`` (the previous version; None:
    this checkout's sources, not compiled), each repeat a fresh process of each, alternately,
    so the machine's drifting load hits both; medians of the trial's CPU and wall seconds and
    of each run's Python reference."""
    runs: dict[str, list[dict[str, object]]] = {"this": [], "baseline": []}
    for _ in range(repeat):
        runs["this"].append(_trial_in_process(ROOT, seconds))
        if baseline is None:
            runs["baseline"].append(_trial_in_process(ROOT, seconds, pure=True))
        else:
            runs["baseline"].append(_trial_in_process(baseline, seconds))

    def med(name: str, key: str) -> float:
        return _median([float(r[key]) for r in runs[name]])  # type: ignore[arg-type]

    cpu, base_cpu = med("this", "trial_cpu_s_median"), med("baseline", "trial_cpu_s_median")
    return {
        "virtual_seconds": seconds,
        "repeat": repeat,
        "baseline": str(baseline) if baseline is not None else f"the sources ({PURE_ENV}=1)",
        "compiled": runs["this"][0].get("compiled"),
        "baseline_compiled": runs["baseline"][0].get("compiled"),
        "target_cpu_s": 0.5,
        "trial_cpu_s_median": cpu,
        "trial_wall_s_median": med("this", "trial_wall_s_median"),
        "baseline_trial_cpu_s_median": base_cpu,
        "baseline_trial_wall_s_median": med("baseline", "trial_wall_s_median"),
        "ratio_cpu_to_baseline": round(cpu / base_cpu, 3),
        "device_alone_wall_s_median": med("this", "device_alone_wall_s_median"),
        "baseline_device_alone_wall_s_median": med("baseline", "device_alone_wall_s_median"),
        "reference_wall_s_median": med("this", "reference_wall_s_median"),
        "baseline_reference_wall_s_median": med("baseline", "reference_wall_s_median"),
        "ratio_cpu_to_reference": round(cpu / med("this", "reference_wall_s_median"), 2),
        "trial_cpu_s_each": [r["trial_cpu_s_median"] for r in runs["this"]],
        "baseline_trial_cpu_s_each": [r["trial_cpu_s_median"] for r in runs["baseline"]],
    }


def _median(values: list[float]) -> float:
    return round(float(np.median(values)), 4)


def _summarise(config: Config, runs: list[dict[str, object]]) -> dict[str, object]:
    """Medians over a configuration's repeats (each with its own reference loop)."""

    def med(key: str, source: list[dict[str, object]] = runs) -> float:
        return _median([float(r[key]) for r in source if r[key] is not None])  # type: ignore[arg-type]

    references = [r["reference"] for r in runs]
    return {
        "process": config.process,
        "switch_interval_s": runs[0]["switch_interval_s"],
        "realtime_granted": all(bool(r["realtime_granted"]) for r in runs),
        "load": config.load,
        "lateness_p50_ms": med("lateness_p50_ms"),
        "lateness_p99_ms": med("lateness_p99_ms"),
        "lateness_p999_ms": med("lateness_p999_ms"),
        "lateness_max_ms": med("lateness_max_ms"),
        "overruns": med("overruns"),
        "loop_rate_hz": med("loop_rate_hz"),
        "reference_p50_ms": med("lateness_p50_ms", references),  # type: ignore[arg-type]
        "reference_p99_ms": med("lateness_p99_ms", references),  # type: ignore[arg-type]
        "ratio_p99_controller_to_reference": med("ratio_p99"),
        "ratio_p99_each_run": [r["ratio_p99"] for r in runs],
        "sample_to_command_median_us": med("sample_to_command_median_us"),
        "sample_to_command_p99_us": med("sample_to_command_p99_us"),
        "faults_seen": sorted({f.split(":")[0] for r in runs for f in r["faults"]}),  # type: ignore[attr-defined]
        "runs": runs,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each run [s]")
    parser.add_argument("--repeat", type=int, default=3, help="runs per configuration")
    parser.add_argument(
        "--only", default=None, help="comma-separated configuration names (default: all)"
    )
    parser.add_argument(
        "--cut-trials",
        type=float,
        default=None,
        metavar="SECONDS",
        help="measure trials cut per hour under load, before/after (see the docstring)",
    )
    parser.add_argument(
        "--virtual-trial",
        type=float,
        default=None,
        metavar="SECONDS",
        help="time a trial of SECONDS in virtual time instead (see the docstring)",
    )
    parser.add_argument(
        "--pure-baseline",
        action="store_true",
        help="with --virtual-trial: time this checkout's sources too (not compiled), alternately",
    )
    parser.add_argument(
        "--baseline",
        type=Path,
        default=None,
        metavar="CHECKOUT",
        help="with --virtual-trial: time the trial of this other checkout too, alternately",
    )
    args = parser.parse_args()
    if args.virtual_trial is not None:
        if args.baseline is not None or args.pure_baseline:
            result = virtual_trial_against(args.virtual_trial, args.repeat, args.baseline)
        else:
            result = virtual_trial(args.virtual_trial, args.repeat)
        print(json.dumps(result, indent=2))
        return
    if args.cut_trials is not None:
        print(json.dumps(cut_trials(args.cut_trials), indent=2))
        return
    configs = [c for c in CONFIGS if args.only is None or c.name in args.only.split(",")]
    # The machine's own noise comes in bursts: each run is preceded by its own reference loop
    # (same scheduling policy), each ratio compares neighbours in time, and the summary takes
    # the median over the repeats.
    summary: dict[str, dict[str, object]] = {}
    for config in configs:
        runs = []
        for _ in range(args.repeat):
            reference = reference_loop(args.seconds, config.realtime_priority)
            result = run_config(config, args.seconds)
            result["reference"] = reference
            result["ratio_p99"] = round(
                float(result["lateness_p99_ms"]) / max(reference["lateness_p99_ms"], 1e-6),  # type: ignore[arg-type]
                2,
            )
            runs.append(result)

        summary[config.name] = _summarise(config, runs)
    out = {
        "period_ms": PERIOD_S * 1e3,
        "seconds_per_run": args.seconds,
        "repeat": args.repeat,
        "target_ratio_p99": 1.5,
        "target_sample_to_command_median_us": PERIOD_S * 1e6 + 200,
        "summary": {
            name: {k: v for k, v in entry.items() if k != "runs"} for name, entry in summary.items()
        },
        "runs": {name: entry["runs"] for name, entry in summary.items()},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
