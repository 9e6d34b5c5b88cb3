"""``crepitus serve`` as a user runs it: prints its URLs, refuses bad flags in one line."""

from __future__ import annotations

from pathlib import Path

from tests.utils.cli import run_serve as run_cli
from tests.utils.server import SECRET, LabServer


def test_serve_prints_the_urls_and_answers(tmp_path: Path) -> None:
    with LabServer(tmp_path, 0.3) as server:
        printed = "".join(server.output)
        assert f"experimenter console: {server.url}/" in printed
        assert f"participant tablet:   {server.url}/participant" in printed
        assert "device sim" in printed
        assert server.get("/api/health")["status"] == "ok"
        assert server.get("/api/whoami")["role"] == "experimenter"  # loopback: no login
        assert (tmp_path / "crepitus.sqlite3").exists()


def test_serve_beyond_loopback_prints_the_secret_and_requires_it(tmp_path: Path) -> None:
    with LabServer(tmp_path, 0.3, "--host", "0.0.0.0") as server:
        printed = "".join(server.output)
        assert f"#key={SECRET}" in printed
        assert f"experimenter secret:  {SECRET}" in printed
        status, body = server.request("GET", "/api/sessions")
        assert status == 401
        assert body["error"] == "unauthorized"
        assert server.get("/api/whoami", token=SECRET)["auth_required"] is True


def test_bad_flags_are_one_line_errors(tmp_path: Path) -> None:
    for args, fragment in [
        (["--device", "usb"], "device must be sim, emulator or serial:PORT"),
        (["--trial-seconds", "-1"], "trial_seconds"),
        (["--secret", "short"], "experimenter_secret"),
        (["--port", "70000"], "port"),
    ]:
        result = run_cli(*args, "--data", str(tmp_path))
        assert result.returncode == 2, (args, result.stderr)
        assert fragment in result.stderr
        assert "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
