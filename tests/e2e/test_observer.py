"""The observer's read-only live view, opened from the console's observer link."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import TABLET_LANDSCAPE, create_session, open_console, require_tickets
from tests.utils.browser import screenshot
from tests.utils.server import LabServer

pytestmark = pytest.mark.e2e


def test_observer_sees_the_live_view_and_cannot_act(browser: Browser, server: LabServer) -> None:
    console = open_console(browser, server)
    create_session(console, "P41")
    console.click("#observer-link")
    link = console.locator("#observer-url")
    expect(link).to_contain_text("/observe#token=", timeout=10_000)
    observer = browser.new_context(viewport=TABLET_LANDSCAPE).new_page()
    sockets: list[str] = []
    observer.on("websocket", lambda socket: sockets.append(socket.url))
    observer.goto(link.inner_text())
    expect(observer.locator("#dev-state")).to_have_text("idle", timeout=15_000)
    expect(observer.locator("#chart canvas")).to_have_count(1)
    assert observer.locator("button").count() == 0
    status = observer.evaluate(
        """async () => {
          const token = localStorage.getItem("crepitus.observer_token");
          const r = await fetch("/api/device/estop",
            {method: "POST", headers: {Authorization: `Bearer ${token}`}});
          return r.status;
        }"""
    )
    assert status == 403
    # The live stream opens with a ticket bought with the observer's token.
    require_tickets(server)
    expect(observer.locator("#live-status")).to_have_text("live", timeout=15_000)
    token = observer.evaluate("localStorage.getItem('crepitus.observer_token')")
    assert sockets and all("?ticket=" in url and token not in url for url in sockets), sockets
    observer.wait_for_timeout(600)
    screenshot(observer, "observer_live")
