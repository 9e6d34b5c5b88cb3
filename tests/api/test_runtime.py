"""Faults from the control thread reach the study engine through the event loop."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.utils.factories import create_session
from tests.utils.waiting import wait_for


def test_a_controller_fault_interrupts_the_running_trial(client: TestClient) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    # What the controller does on a fault: call its listeners from the control thread.
    runtime.controller.estop()

    def trial_now() -> dict[str, Any]:
        body = client.get(f"/api/sessions/{sid}").json()
        found: dict[str, Any] = next(t for t in body["trials"] if t["id"] == trial_id)
        return found

    assert wait_for(lambda: trial_now()["status"] == "interrupted", timeout_s=10.0, poll_s=0.02)
    body = client.get(f"/api/sessions/{sid}").json()
    trial = trial_now()
    assert "cut by the controller" in trial["reason"]
    assert body["phase"] == "idle"
    assert runtime.active is None
    status = client.get("/api/device").json()
    assert status["torque_enabled"] is False
    assert status["in_trial"] is False
