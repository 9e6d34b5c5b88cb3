"""E-stop during a trial: torque off at once, the trial interrupted, clearing needs confirmation."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import create_session, open_console, open_participant, start_trial
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e


def test_estop_during_a_trial(browser: Browser, long_server: LabServer) -> None:
    server = long_server
    console = open_console(browser, server)
    participant = open_participant(browser, server, create_session(console, "P21"))
    start_trial(console)
    expect(participant.locator("#trial")).to_be_visible(timeout=15_000)
    expect(participant.locator("#trial h1")).to_have_text("Examine the knee")
    expect(participant.locator("#time-left")).to_have_text(
        __import__("re").compile(r"^(2\d|30)$"), timeout=15_000
    )
    expect(console.locator("#countdown")).to_contain_text(" s")
    assert server.get("/api/device", token=SECRET)["torque_enabled"] is True
    console.wait_for_timeout(800)  # let the live plot fill a little for the screenshot
    screenshot(console, "console_trial_running")
    screenshot(participant, "participant_examine")

    console.click("#estop")
    expect(console.locator("#estop-banner")).to_be_visible(timeout=10_000)
    device = server.get("/api/device", token=SECRET)
    assert device["estopped"] is True
    assert device["torque_enabled"] is False
    assert device["in_trial"] is False
    session = server.get("/api/sessions", token=SECRET)[0]
    first = session["trials"][0]
    assert first["status"] == "interrupted"
    assert "e-stop" in first["reason"]
    expect(participant.locator("#waiting")).to_be_visible(timeout=10_000)
    screenshot(console, "console_estop_latched")

    # Starting is blocked while latched: the button is disabled and says why; the API refuses.
    expect(console.locator("#start")).to_be_disabled(timeout=10_000)
    start = console.locator("#start")
    expect(start).to_have_attribute("title", "Clear the e-stop or the faults first")
    status, refused = server.request(
        "POST", f"/api/sessions/{session['id']}/trials/start", {}, token=SECRET
    )
    assert status == 409
    assert "e-stop" in refused["detail"]

    # Clearing asks first; cancelling keeps it latched.
    console.click("#estop-clear")
    expect(console.locator("#confirm-dialog")).to_be_visible()
    screenshot(console, "console_estop_confirm")
    console.click("#confirm-dialog button[value=cancel]")
    console.wait_for_timeout(300)
    assert server.get("/api/device", token=SECRET)["estopped"] is True
    console.click("#estop-clear")
    console.click("#confirm-ok")
    expect(console.locator("#estop-banner")).to_be_hidden(timeout=10_000)
    assert server.get("/api/device", token=SECRET)["estopped"] is False
    assert server.get("/api/device", token=SECRET)["torque_enabled"] is False

    # The interrupted combination is run again.
    start_trial(console)
    expect(participant.locator("#trial")).to_be_visible(timeout=15_000)
