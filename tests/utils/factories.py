"""Factories for settings, in-process apps and paired participants."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from backend.api.app import create_app
from backend.hardware.profile import DEFAULT_PROFILE_PATH
from backend.settings import Settings
from tests.utils.waiting import wait_for

REPO = Path(__file__).resolve().parents[2]
EXPERIMENT = "crepitus_rating"
#: Where Starlette's in-process test client says it is (``http://testserver``, and
#: ``ws://testserver`` for WebSockets): test apps allow that Host, and the client sends the
#: Origin a page of that server would (the cross-site guard wants one on POSTs).
BASE_URL = "http://testserver"


def lenient_profile(folder: Path, watchdog_ms: int = 1000) -> Path:
    """The dummy's profile with a longer device watchdog, written to ``folder``.

    The shared 2-core test machine stalls processes for more than the real 20 ms now and then;
    the simulated device's watchdog would then (rightly) latch a fault and cut the trial (we
    measured 150 ms loop stalls at load 5 with Chromium running). API
    tests are about the API, so they give the device more slack.
    """
    text = DEFAULT_PROFILE_PATH.read_text(encoding="utf-8")
    lines = [
        f"watchdog_ms = {watchdog_ms}" if line.startswith("watchdog_ms") else line
        for line in text.splitlines()
    ]
    assert any(line == f"watchdog_ms = {watchdog_ms}" for line in lines), "profile changed"
    path = folder / "lenient_profile.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def make_settings(data_dir: Path, **overrides: Any) -> Settings:
    """Settings for a test server: simulated device, short trials, a fixed secret."""
    values: dict[str, Any] = {
        # In-process API tests use the thread (fast to start); the e2e tests run `crepitus
        # serve` with its default, the controller process, and test_trials_process.py covers it
        # in process too.
        "controller": "thread",
        "stale_sample_ms": 1000.0,  # tolerate a loaded test machine's stalls
        "device_profile": lenient_profile(data_dir),
        "data_dir": data_dir,
        "trial_seconds": 0.3,
        "experimenter_secret": "test-secret-0123456789",
        "allowed_hosts": ("testserver",),
    }
    values.update(overrides)
    return Settings(**values)


@contextmanager
def lab_client(data_dir: Path, **overrides: Any) -> Iterator[TestClient]:
    """A started app (real controller on the simulated device, real store) and its client."""
    app = create_app(make_settings(data_dir, **overrides))
    with TestClient(app, headers={"Origin": BASE_URL}) as client:
        yield client


def experimenter_headers(client: TestClient) -> dict[str, str]:
    return {"Authorization": f"Bearer {client.app.state.experimenter_secret}"}  # type: ignore[attr-defined]


def create_session(
    client: TestClient, participant: str = "P01", headers: dict[str, str] | None = None
) -> dict[str, Any]:
    response = client.post(
        "/api/sessions",
        json={"experiment": EXPERIMENT, "participant": participant},
        headers=headers or {},
    )
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def pair_participant(
    client: TestClient, session_id: str, headers: dict[str, str] | None = None
) -> dict[str, str]:
    """Pair a participant with ``session_id``; returns its Authorization header."""
    code = client.post(f"/api/sessions/{session_id}/pairing", headers=headers or {})
    assert code.status_code == 201, code.text
    paired = client.post("/api/pair", json={"code": code.json()["code"]})
    assert paired.status_code == 200, paired.text
    return {"Authorization": f"Bearer {paired.json()['token']}"}


def trial_running(client: TestClient, session_id: str) -> bool:
    """True while the app's runtime holds a trial of the session (a look at its memory).

    Waits check this before they read the session: a read builds every trial's model (tens of
    ms), and reads back to back hold the GIL from the app's 1 kHz loop thread.
    """
    active = client.app.state.runtime.active  # type: ignore[attr-defined]
    return active is not None and active.session_id == session_id


def wait_for_phase(
    client: TestClient, session_id: str, phase: str, timeout_s: float = 10.0
) -> Any:
    """Poll the session until it reaches ``phase`` (e.g. after the countdown ran out); while a
    trial of it runs, only ``running`` can be reached, so it is read only then."""
    seen: list[Any] = []

    def reached() -> bool:
        if phase != "running" and trial_running(client, session_id):
            return False
        seen.append(client.get(f"/api/sessions/{session_id}").json())
        return bool(seen[-1]["phase"] == phase)

    if not wait_for(reached, timeout_s, poll_s=0.02):
        last = seen[-1]["phase"] if seen else "running (its trial never ended)"
        raise AssertionError(f"session stayed {last}, wanted {phase}")
    return seen[-1]
