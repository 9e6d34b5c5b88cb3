"""A real ``crepitus serve`` in a subprocess on a free port, ready when /api/health answers."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import TracebackType
from typing import Any

from tests.utils.factories import lenient_profile

SECRET = "e2e-secret-0123456789"


class LabServer:
    """``with LabServer(tmp) as server: server.url ...``; stops with SIGINT (graceful).

    :meth:`kill` ends it with SIGKILL (no shutdown code runs, as in a crash or a power cut) and
    :meth:`restart` starts it again on the same port and data folder, so open pages reach it at
    the same origin.
    """

    def __init__(self, data_dir: Path, trial_seconds: float = 0.3, *extra: str) -> None:
        self.data_dir = data_dir
        self.args = [
            sys.executable, "-m", "backend.cli", "serve",
            "--port", "0",
            "--data", str(data_dir),
            "--trial-seconds", str(trial_seconds),
            "--profile", str(lenient_profile(data_dir)),
            "--secret", SECRET,
            *extra,
        ]  # fmt: skip
        self.process: subprocess.Popen[str] | None = None
        self.url = ""
        self.output: list[str] = []

    def kill(self) -> None:
        """SIGKILL the server and wait until it is gone (its port is then closed)."""
        assert self.process is not None and self.process.poll() is None, "server not running"
        self.process.kill()
        self.process.wait(timeout=10)
        if self.process.stdout is not None:
            self.output.extend(self.process.stdout.readlines())
            self.process.stdout.close()

    def restart(self) -> None:
        """Start the killed or stopped server again, on the same port and data folder; returns
        once /api/health answers."""
        assert self.process is not None and self.process.poll() is not None, "still running"
        port = self.url.rsplit(":", 1)[1]
        self.args[self.args.index("--port") + 1] = port
        self.output.append(f"---- restarted on port {port} ----\n")
        self.url = ""
        self.__enter__()
        assert self.url.endswith(f":{port}"), (self.url, port)

    def __enter__(self) -> LabServer:
        # A loaded CI machine stalls for 100+ ms now and then; in a real lab 15 ms stands.
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "CREPITUS_STALE_SAMPLE_MS": "1000"}
        self.process = subprocess.Popen(
            self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
        )
        assert self.process.stdout is not None
        deadline = time.monotonic() + 60.0
        for line in self.process.stdout:
            self.output.append(line)
            found = re.search(r"experimenter console: (http://[^/\s]+)/", line)
            if found:
                self.url = found.group(1)
            if "API docs:" in line:  # the last line of the banner
                break
            if time.monotonic() > deadline:
                break
        if not self.url:
            self.__exit__(None, None, None)
            raise RuntimeError("crepitus serve printed no URL:\n" + "".join(self.output))
        self._wait_ready(deadline)
        return self

    def _wait_ready(self, deadline: float) -> None:
        while True:
            try:
                if self.get("/api/health")["status"] == "ok":
                    return
            except (urllib.error.URLError, ConnectionError):
                pass
            if time.monotonic() > deadline or (self.process and self.process.poll() is not None):
                raise RuntimeError("server never became healthy:\n" + "".join(self.output))
            time.sleep(0.05)

    def request(self, method: str, path: str, body: object | None = None,
                token: str | None = None) -> tuple[int, Any]:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, method=method)
        request.add_header("Content-Type", "application/json")
        request.add_header("Origin", self.url)  # as the server's own pages do
        if token:
            request.add_header("Authorization", f"Bearer {token}")
        try:
            with urllib.request.urlopen(request, timeout=10) as response:
                text = response.read().decode()
                status = response.status
        except urllib.error.HTTPError as error:
            text = error.read().decode()
            status = error.code
        return status, json.loads(text) if text.startswith(("{", "[")) else text

    def get(self, path: str, token: str | None = None) -> Any:
        status, body = self.request("GET", path, token=token)
        assert status == 200, (path, status, body)
        return body

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        process = self.process
        if process is None:
            return
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=5)
        if process.stdout is not None and not process.stdout.closed:  # closed by kill()
            self.output.extend(process.stdout.readlines())
            process.stdout.close()
