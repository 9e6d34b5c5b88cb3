"""Live telemetry under load: 20 WebSocket clients on a real ``crepitus serve``.

Prints JSON: the latency from the controller producing a sample (its ``wall_time``) to a
client receiving it (p50/p99/max, ms; target p99 ≤ 50 ms), and the controller's lateness
(p50/p99/max, ms, over its last 10 000 ticks ≈ 10 s) measured in the same run first without
clients and then with them, with the ratio. A trial runs throughout, so the model is rendering.

The clients are Python ``websockets`` clients in this process, standing in for browsers (the
same server path: JSON batches over a WebSocket; parsing in a browser is not included).
Run: ``.venv/bin/python benchmarks/web.py [--clients 20] [--seconds 12]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.utils.server import SECRET, LabServer  # noqa: E402  (after the path fix)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    index = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[index]


def lateness(server: LabServer) -> dict[str, float]:
    d = server.get("/api/device", token=SECRET)
    return {
        "p50_ms": round(d["lateness_p50_ms"], 3),
        "p99_ms": round(d["lateness_p99_ms"], 3),
        "max_ms": round(d["lateness_max_ms"], 3),
        "loop_rate_hz": round(d["loop_rate_hz"], 1),
        "overruns_total": d["overruns"],
    }


async def client(url: str, stop: asyncio.Event, latencies: list[float], dropped: list[int]) -> None:
    async with connect(url, max_size=2**22) as ws:
        last_dropped = 0
        while not stop.is_set():
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except TimeoutError:
                continue
            received = time.time()
            message = json.loads(raw)
            latencies.extend((received - w) * 1000.0 for w in message["wall_time"])
            last_dropped = message["dropped"]
        dropped.append(last_dropped)


async def with_clients(server: LabServer, clients: int, seconds: float) -> dict[str, object]:
    url = server.url.replace("http://", "ws://") + f"/api/live?token={SECRET}"
    stop = asyncio.Event()
    latencies: list[float] = []
    dropped: list[int] = []
    tasks = [asyncio.create_task(client(url, stop, latencies, dropped)) for _ in range(clients)]
    await asyncio.sleep(1.0)  # connect and settle
    latencies.clear()
    await asyncio.sleep(seconds)
    loaded = await asyncio.to_thread(lateness, server)
    stop.set()
    await asyncio.gather(*tasks)
    return {
        "samples": len(latencies),
        "latency_ms": {
            "p50": round(percentile(latencies, 50), 3),
            "p99": round(percentile(latencies, 99), 3),
            "max": round(max(latencies, default=float("nan")), 3),
            "mean": round(statistics.fmean(latencies), 3) if latencies else float("nan"),
        },
        "dropped_batches_total": sum(dropped),
        "lateness": loaded,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=12.0, help="per phase (window ≈ 10 s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, LabServer(Path(tmp), 600.0) as server:
        status, session = server.request(
            "POST", "/api/sessions", {"experiment": "crepitus_rating", "participant": "BENCH"},
            token=SECRET,
        )
        assert status == 201, session
        status, started = server.request(
            "POST", f"/api/sessions/{session['id']}/trials/start", {}, token=SECRET
        )
        assert status == 200, started
        time.sleep(args.seconds)
        baseline = lateness(server)
        loaded = asyncio.run(with_clients(server, args.clients, args.seconds))
        loaded_lateness = loaded.pop("lateness")
        assert isinstance(loaded_lateness, dict)
        result = {
            "benchmark": "web live telemetry",
            "clients": args.clients,
            "phase_seconds": args.seconds,
            **loaded,
            "latency_target_p99_ms": 50.0,
            "latency_target_met": loaded["latency_ms"]["p99"] <= 50.0,  # type: ignore[index]
            "controller_lateness_without_clients": baseline,
            "controller_lateness_with_clients": loaded_lateness,
            "lateness_p99_ratio_with_over_without": round(
                loaded_lateness["p99_ms"] / baseline["p99_ms"], 3
            )
            if baseline["p99_ms"] > 0
            else None,
        }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
