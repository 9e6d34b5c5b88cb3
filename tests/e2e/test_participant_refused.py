"""A participant's tablet trying experimenter endpoints with its own token is refused."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import create_session, open_console, open_participant
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e

PROBE = """async ([method, path]) => {
  const token = localStorage.getItem("crepitus.participant_token");
  const response = await fetch(path, {
    method, headers: {Authorization: `Bearer ${token}`, "Content-Type": "application/json"},
    body: method === "POST" ? "{}" : undefined,
  });
  return [response.status, await response.text()];
}"""


def test_participant_cannot_use_experimenter_endpoints(
    browser: Browser, server: LabServer
) -> None:
    console = open_console(browser, server)
    participant = open_participant(browser, server, create_session(console, "P31"))
    sid = server.get("/api/sessions", token=SECRET)[0]["id"]
    for method, path in [
        ("GET", "/api/sessions"),
        ("GET", f"/api/sessions/{sid}"),
        ("POST", f"/api/sessions/{sid}/trials/start"),
        ("POST", "/api/device/estop"),
        ("GET", f"/api/sessions/{sid}/export.csv"),
        ("POST", f"/api/sessions/{sid}/pairing"),
    ]:
        status, body = participant.evaluate(PROBE, [method, path])
        assert status == 403, (method, path, status, body)
        assert '"forbidden"' in body
        assert "T_smax" not in body
    own, body = participant.evaluate(PROBE, ["GET", "/api/participant/state"])
    assert own == 200
    assert "T_smax" not in body and "params" not in body
    # Nothing changed on the server, and the live stream refuses the participant too.
    assert server.get("/api/device", token=SECRET)["estopped"] is False
    assert server.get(f"/api/sessions/{sid}", token=SECRET)["phase"] == "idle"
    code = participant.evaluate(
        """() => new Promise((resolve) => {
          const token = localStorage.getItem("crepitus.participant_token");
          const ws = new WebSocket(`ws://${location.host}/api/live?token=${token}`);
          ws.onclose = (event) => resolve(event.code);
          ws.onmessage = () => resolve("message");
        })"""
    )
    assert code == 4403
    # The participant page itself offers nothing but its screen.
    expect(participant.locator("button:visible")).to_have_count(0)
    screenshot(participant, "participant_paired_idle")
