"""Live telemetry under load: 20 WebSocket clients on a real ``crepitus serve``.

Prints JSON: the latency from the controller producing a sample (its ``wall_time``) to a
client receiving it (p50/p99/max, ms; target p99 ≤ 50 ms), and the controller's lateness
(p50/p99/max, ms, over its last 10 000 ticks ≈ 10 s) measured in the same run first without
clients and then with them, with the ratio. A trial runs throughout, so the model is rendering.

One of the clients is the real experimenter console in Debian's Chromium (headless, via
Playwright): it reports its own receipt latency (``Date.now()`` at the WebSocket message against
``wall_time``) and how often the live chart redrew (frames per second). The other clients are
Python ``websockets`` clients in this process (the same server path; receipt time taken before
parsing). Without ``/usr/bin/chromium`` all clients are Python ones.
Run: ``.venv/bin/python benchmarks/web.py [--clients 20] [--seconds 12] [--no-browser]``.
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
from typing import Any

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


def summary(latencies: list[float]) -> dict[str, float]:
    return {
        "p50": round(percentile(latencies, 50), 3),
        "p99": round(percentile(latencies, 99), 3),
        "max": round(max(latencies, default=float("nan")), 3),
        "mean": round(statistics.fmean(latencies), 3) if latencies else float("nan"),
    }


async def with_clients(
    server: LabServer, clients: int, seconds: float, browser: BrowserClient | None
) -> dict[str, object]:
    url = server.url.replace("http://", "ws://") + f"/api/live?token={SECRET}"
    stop = asyncio.Event()
    latencies: list[float] = []
    dropped: list[int] = []
    python_clients = clients - (1 if browser else 0)
    tasks = [
        asyncio.create_task(client(url, stop, latencies, dropped)) for _ in range(python_clients)
    ]
    await asyncio.sleep(1.0)  # connect and settle
    latencies.clear()
    if browser:
        await asyncio.to_thread(browser.reset)
    await asyncio.sleep(seconds)
    loaded = await asyncio.to_thread(lateness, server)
    in_browser = await asyncio.to_thread(browser.read) if browser else None
    stop.set()
    await asyncio.gather(*tasks)
    everything = latencies + (in_browser["latencies"] if in_browser else [])
    result: dict[str, object] = {
        "samples": len(everything),
        "latency_ms": summary(everything),
        "python_clients": python_clients,
        "dropped_batches_total": sum(dropped),
        "lateness": loaded,
    }
    if in_browser:
        result["chromium_console"] = {
            "samples": len(in_browser["latencies"]),
            "latency_ms": summary(in_browser["latencies"]),
            "chart_frames_per_s": round(in_browser["frames"] / in_browser["seconds"], 1),
        }
    return result


class BrowserClient:
    """The experimenter console in headless Chromium, on its own thread (sync Playwright)."""

    def __init__(self, server: LabServer) -> None:
        import concurrent.futures

        self._pool = concurrent.futures.ThreadPoolExecutor(1)
        self._pool.submit(self._open, server).result(timeout=60)

    def _open(self, server: LabServer) -> None:
        from playwright.sync_api import sync_playwright

        from tests.utils.browser import launch

        self._playwright = sync_playwright().start()
        self._browser = launch(self._playwright)
        self._page = self._browser.new_page(viewport={"width": 1180, "height": 820})
        self._page.goto(f"{server.url}/#key={SECRET}")
        sid = server.get("/api/sessions", token=SECRET)[0]["id"]
        self._page.evaluate(f"localStorage.setItem('crepitus.session', '{sid}')")
        self._page.reload()
        self._page.wait_for_function("window.crepitusLive && window.crepitusLive.received > 0")

    def reset(self) -> None:
        self._pool.submit(self._reset).result(timeout=30)

    def _reset(self) -> None:
        self._t0 = time.monotonic()
        self._frames0 = self._page.evaluate("window.crepitusLive.frames")
        self._page.evaluate("window.crepitusLive.latenciesMs.length = 0")

    def read(self) -> dict[str, Any]:
        return self._pool.submit(self._read).result(timeout=30)

    def _read(self) -> dict[str, Any]:
        frames = self._page.evaluate("window.crepitusLive.frames") - self._frames0
        latencies = self._page.evaluate("Array.from(window.crepitusLive.latenciesMs)")
        return {"frames": frames, "seconds": time.monotonic() - self._t0, "latencies": latencies}

    def close(self) -> None:
        def shut() -> None:
            self._browser.close()
            self._playwright.stop()

        self._pool.submit(shut).result(timeout=30)
        self._pool.shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=12.0, help="per phase (window ≈ 10 s)")
    parser.add_argument("--no-browser", action="store_true", help="only Python clients")
    args = parser.parse_args()
    use_browser = not args.no_browser and Path("/usr/bin/chromium").exists()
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
        loaded = asyncio.run(with_clients(server, args.clients, args.seconds, None))
        loaded_lateness = loaded.pop("lateness")
        assert isinstance(loaded_lateness, dict)
        with_browser: dict[str, object] | None = None
        if use_browser:
            # A second phase with the real console in Chromium as one of the clients. Chromium
            # renders on this same machine (a tablet would not), so its CPU use also shows in
            # the controller's lateness; that is reported apart from the clean comparison.
            browser = BrowserClient(server)
            try:
                with_browser = asyncio.run(
                    with_clients(server, args.clients, args.seconds, browser)
                )
            finally:
                browser.close()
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
            "with_chromium_console_as_one_client": with_browser,
        }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
