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
    # The browser's WebSocket opens /api/live only with a ticket, and none is issued to a
    # participant (its token in ?token= is not accepted anywhere).
    status, body = participant.evaluate(
        """async () => {
          const token = localStorage.getItem("crepitus.participant_token");
          const response = await fetch("/api/tickets", {
            method: "POST", body: JSON.stringify({path: "/api/live"}),
            headers: {Authorization: `Bearer ${token}`, "Content-Type": "application/json"},
          });
          return [response.status, await response.text()];
        }"""
    )
    assert status == 403, body
    assert '"ticket_refused"' in body
    # The participant page itself offers nothing but its screen.
    expect(participant.locator("button:visible")).to_have_count(0)
    screenshot(participant, "participant_paired_idle")
