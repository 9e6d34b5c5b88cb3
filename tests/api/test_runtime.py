"""Faults from the control thread reach the study engine through the event loop."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from tests.utils.factories import create_session


def test_a_controller_fault_interrupts_the_running_trial(client: TestClient) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    # What the controller does on a fault: call its listeners from the control thread.
    runtime.controller.estop()
    deadline = time.monotonic() + 10.0
    while True:
        body = client.get(f"/api/sessions/{sid}").json()
        trial = next(t for t in body["trials"] if t["id"] == trial_id)
        if trial["status"] == "interrupted" or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    assert trial["status"] == "interrupted"
    assert "cut by the controller" in trial["reason"]
    assert body["phase"] == "idle"
    assert runtime.active is None
    status = client.get("/api/device").json()
    assert status["torque_enabled"] is False
    assert status["in_trial"] is False
