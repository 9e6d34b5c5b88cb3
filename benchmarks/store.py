"""Benchmark of the store: rating commit latency (including fsync) and telemetry saves.

Prints one JSON object. ``rating_commit_ms`` times the whole ``SessionService.submit_rating``
call (validation, reads, ``BEGIN IMMEDIATE … COMMIT`` with WAL + ``synchronous=FULL``);
``baseline_commit_ms`` times a bare one-row INSERT + COMMIT with the same pragmas on the same
disk, measured in the same run, so ``ratio_p50`` shows the service's overhead over the fsync
floor. ``rating_during_telemetry_ms`` repeats the rating timing while another thread saves
60 000-row traces, to show the telemetry save is off the rating path.
``answer_commit_ms`` times ``SessionService.submit_answers`` of ``training_crepitus`` (four
questions: a choice, a range, a direction and a note, one row each in the same transaction),
beside the rating commit of the same run (``answer_vs_rating_p50``; issue 13).
``session_read_ms`` times ``SessionService.get_session`` (what the console polls every 0.3 s)
of a 54-trial grid session and of the ``training_mixed`` case set, beside the same read with
every trial's render model built afresh, as before the store kept built models
(``session_read_unshared_ms``; the ratio is this run's).
Target: rating commit p99 ≤ 20 ms.

Usage: ``python benchmarks/store.py [--dir DIR] [--sessions N]``.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from backend.store import assemble  # noqa: E402
from backend.store.database import connect  # noqa: E402
from backend.store.public import DB_FILENAME  # noqa: E402
from backend.store.service import SessionService  # noqa: E402
from backend.store.traces import validate_columns, write_trace  # noqa: E402

EXPERIMENTS = REPO / "experiments"
TRACE_ROWS = 60_000  # 60 s at 1 kHz


def summary(samples_s: list[float]) -> dict[str, float]:
    ms = np.asarray(samples_s) * 1e3
    return {
        "n": int(ms.size),
        "p50": round(float(np.percentile(ms, 50)), 3),
        "p99": round(float(np.percentile(ms, 99)), 3),
        "max": round(float(ms.max()), 3),
        "mean": round(float(ms.mean()), 3),
    }


def trace() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    t = np.arange(TRACE_ROWS) * 1e-3
    return {
        "t": t,
        "phi": np.cumsum(rng.normal(0, 1e-3, TRACE_ROWS)),
        "phi_dot": rng.normal(0, 1, TRACE_ROWS),
        "theta": np.cumsum(rng.normal(0, 1e-3, TRACE_ROWS)),
        "torque": rng.uniform(-0.8, 0.8, TRACE_ROWS),
        "command": rng.uniform(-2, 2, TRACE_ROWS),
        "phase": (rng.random(TRACE_ROWS) < 0.5).astype(np.int8),
        "flags": np.zeros(TRACE_ROWS, dtype=np.uint32),
    }


def rate_sessions(service: SessionService, sessions: int, tag: str) -> list[float]:
    samples = []
    for number in range(sessions):
        view = service.create_session("crepitus_rating", f"B{tag}{number}", "experimenter")
        for index in range(view.planned_trials):
            trial = service.start_trial(view.session_id, "experimenter")
            service.end_trial(view.session_id, "experimenter")
            value = 1.0 + (index % 41) * 0.05
            start = time.perf_counter()
            service.submit_rating(
                view.session_id, trial.trial_id, value, f"{tag}-{number}-{index}", "participant"
            )
            samples.append(time.perf_counter() - start)
    return samples


#: One training_crepitus submission: every question answered (4 answer rows).
ANSWERS = {"crepitus": "present", "where": [0.5, 1.3], "direction": "flexion", "note": "mid"}


def answer_sessions(service: SessionService, sessions: int) -> list[float]:
    samples = []
    for number in range(sessions):
        view = service.create_session("training_crepitus", f"BT{number}", "experimenter")
        for index in range(view.planned_trials):
            trial = service.start_trial(view.session_id, "experimenter")
            service.end_trial(view.session_id, "experimenter")
            start = time.perf_counter()
            service.submit_answers(
                view.session_id, trial.trial_id, ANSWERS, f"t-{number}-{index}", "participant"
            )
            samples.append(time.perf_counter() - start)
    return samples


def baseline(path: Path, count: int) -> list[float]:
    connection = connect(path)
    connection.execute("CREATE TABLE IF NOT EXISTS bench (id INTEGER PRIMARY KEY, value REAL)")
    samples = []
    for index in range(count):
        start = time.perf_counter()
        connection.execute("BEGIN IMMEDIATE")
        connection.execute("INSERT INTO bench (value) VALUES (?)", (float(index),))
        connection.execute("COMMIT")
        samples.append(time.perf_counter() - start)
    connection.close()
    return samples


def telemetry_saves(directory: Path, count: int, compressed: bool) -> list[float]:
    arrays = validate_columns("bench", trace())
    samples = []
    for index in range(count):
        path = directory / f"{'z' if compressed else 'u'}{index}.npz"
        start = time.perf_counter()
        if compressed:
            with open(path, "wb") as handle:
                np.savez_compressed(handle, **arrays)
        else:
            write_trace(path, arrays)
        samples.append(time.perf_counter() - start)
    return samples


def session_reads(service: SessionService, reads: int) -> dict[str, object]:
    """Median ms of a session read per experiment, with models shared and built afresh."""
    result: dict[str, object] = {}
    for experiment in ("crepitus_rating", "training_mixed"):
        sid = service.create_session(experiment, "Bread", "experimenter").session_id
        shared: list[float] = []
        unshared: list[float] = []
        for _ in range(reads):  # alternately, so both see the same moments of the machine
            start = time.perf_counter()
            service.get_session(sid)
            shared.append(time.perf_counter() - start)
            assemble._built_model.cache_clear()
            start = time.perf_counter()
            service.get_session(sid)
            unshared.append(time.perf_counter() - start)
        result[experiment] = {
            "session_read_ms": round(statistics.median(shared) * 1e3, 2),
            "session_read_unshared_ms": round(statistics.median(unshared) * 1e3, 2),
            "ratio": round(statistics.median(shared) / statistics.median(unshared), 3),
        }
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=None, help="scratch folder (default: temp)")
    parser.add_argument("--sessions", type=int, default=6, help="sessions of 54 ratings each")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=args.dir) as scratch:
        root = Path(scratch)
        service = SessionService(root / DB_FILENAME, EXPERIMENTS)
        base = baseline(root / "baseline.sqlite3", 54 * args.sessions)
        ratings = rate_sessions(service, args.sessions, "a")
        answers = answer_sessions(service, max(1, 54 * args.sessions // 10))
        reads = session_reads(service, 21)

        view = service.create_session("crepitus_rating", "Btele", "experimenter")
        trial_ids = [t.trial_id for t in view.trials]
        columns = trace()
        save_samples: list[float] = []
        stop = threading.Event()

        def saver() -> None:
            for trial_id in trial_ids:
                if stop.is_set():
                    return
                start = time.perf_counter()
                service.save_telemetry(trial_id, columns)
                save_samples.append(time.perf_counter() - start)

        thread = threading.Thread(target=saver)
        thread.start()
        during = rate_sessions(service, 2, "b")
        stop.set()
        thread.join()
        service.close()

        uncompressed = telemetry_saves(root, 10, compressed=False)
        compressed = telemetry_saves(root, 5, compressed=True)
        trace_bytes = (root / "u0.npz").stat().st_size

    result = {
        "benchmark": "store",
        "target": {"rating_commit_p99_ms": 20.0},
        "rating_commit_ms": summary(ratings),
        "baseline_commit_ms": summary(base),
        "ratio_p50": round(statistics.median(ratings) / statistics.median(base), 2),
        "ratio_p99": round(float(np.percentile(ratings, 99)) / float(np.percentile(base, 99)), 2),
        "answer_commit_ms": summary(answers),
        "answer_vs_rating_p50": round(statistics.median(answers) / statistics.median(ratings), 2),
        "rating_during_telemetry_ms": summary(during),
        "telemetry_save_service_ms": summary(save_samples) if save_samples else None,
        "telemetry_write_npz_ms": summary(uncompressed),
        "telemetry_write_npz_compressed_ms": summary(compressed),
        "telemetry_file_bytes": trace_bytes,
        "session_read": reads,
        "meets_target": bool(np.percentile(ratings, 99) * 1e3 <= 20.0),
        "sqlite_version": sqlite3.sqlite_version,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
