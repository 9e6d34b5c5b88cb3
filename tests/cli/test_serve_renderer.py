"""``crepitus serve --renderer auto|host`` and the renderer ``/api/device`` reports."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from backend.cli.serve import _settings, add_arguments
from tests.utils.cli import run_serve
from tests.utils.factories import create_session, lab_client, wait_for_phase


def parsed(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


def test_the_renderer_flag_reaches_the_control_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    assert _settings(parsed()).control.renderer == "auto"
    assert _settings(parsed("--renderer", "host")).control.renderer == "host"
    # Merged with the other control settings from the environment; the flag wins.
    monkeypatch.setenv("CREPITUS_CONTROL__STALE_SAMPLE_MS", "40")
    monkeypatch.setenv("CREPITUS_CONTROL__RENDERER", "host")
    settings = _settings(parsed("--renderer", "auto"))
    assert settings.control.renderer == "auto" and settings.control.stale_sample_ms == 40.0
    assert _settings(parsed()).control.renderer == "host"


def test_an_unknown_renderer_is_refused_naming_the_choices() -> None:
    result = run_serve("--renderer", "gpu")
    assert result.returncode == 2
    assert "--renderer" in result.stderr and "'auto', 'host'" in result.stderr


@pytest.mark.realtime
@pytest.mark.parametrize(
    ("renderer", "shown", "rate_hz"), [("auto", "device", 10_000.0), ("host", "host", 1000.0)]
)
def test_api_device_shows_the_renderer_of_the_running_and_last_trial(
    tmp_path: Path, renderer: str, shown: str, rate_hz: float
) -> None:
    with lab_client(tmp_path, device="emulator", control={"renderer": renderer}) as client:
        before = client.get("/api/device").json()
        assert before["renderer"] is None and before["render_rate_hz"] == 0.0
        sid = create_session(client)["id"]
        started = client.post(f"/api/sessions/{sid}/trials/start")
        assert started.status_code == 200, started.text
        running = client.get("/api/device").json()
        assert running["in_trial"] is True
        assert (running["renderer"], running["render_rate_hz"]) == (shown, rate_hz)
        wait_for_phase(client, sid, "awaiting_rating")
        after = client.get("/api/device").json()  # the last trial's, once it ended
        assert after["in_trial"] is False
        assert (after["renderer"], after["render_rate_hz"]) == (shown, rate_hz)
