"""Page helpers for the two screens, shared by the browser tests."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.utils.server import SECRET, LabServer
from tests.utils.waiting import soon as soon  # with the page helpers, for the browser tests

TABLET_LANDSCAPE = {"width": 1180, "height": 820}
TABLET_PORTRAIT = {"width": 820, "height": 1180}


def open_console(browser: Browser, server: LabServer, landscape: bool = True) -> Page:
    context = browser.new_context(viewport=TABLET_LANDSCAPE if landscape else TABLET_PORTRAIT)
    page = context.new_page()
    page.goto(f"{server.url}/#key={SECRET}")
    expect(page.locator("#dev-conn")).to_have_text("connected", timeout=15_000)
    return page


def create_session(page: Page, participant: str, experiment: str | None = None) -> str:
    """Creates a session on the console (of ``experiment``, else the first listed); returns the
    pairing code shown."""
    if experiment is not None:
        page.select_option("#experiment", experiment)
    page.fill("#participant", participant)
    page.click("#create")
    expect(page.locator("#run")).to_be_visible(timeout=15_000)
    code = page.locator("#pair-code")
    expect(code).to_have_text(_six_chars(), timeout=15_000)
    return code.inner_text().replace(" ", "")


def _six_chars() -> object:
    import re

    return re.compile(r"^[A-Z0-9]{3} [A-Z0-9]{3}$")


def open_participant(browser: Browser, server: LabServer, code: str) -> Page:
    context = browser.new_context(viewport=TABLET_PORTRAIT, has_touch=True)
    page = context.new_page()
    page.goto(f"{server.url}/participant")
    expect(page.locator("#pair")).to_be_visible()
    page.fill("#code", code)
    page.click("#pair-button")
    expect(page.locator("#waiting")).to_be_visible(timeout=15_000)
    return page


def start_trial(console: Page) -> None:
    start = console.locator("#start")
    soon(expect(start).to_be_enabled)
    start.click()


def await_rating_screen(participant: Page, console: Page, server: LabServer) -> None:
    """Wait for the rating screen; on failure say what the console and the server report."""
    try:
        soon(expect(participant.locator("#rating")).to_be_visible)
    except AssertionError:
        message = console.locator("#message").text_content()
        faults = server.get("/api/device", token=SECRET)["faults"]
        trials = server.get("/api/sessions", token=SECRET)[0]["trials"]
        cut = [(t["overall_index"], t["status"], t["reason"]) for t in trials if t["reason"]]
        raise AssertionError(
            f"no rating screen: console {message!r}, faults {faults}, {cut}"
        ) from None


def rate(participant: Page, value: float, nudges: int = 0) -> None:
    """Move the slider to ``value``, press + ``nudges`` times, submit and confirm."""
    soon(expect(participant.locator("#rating")).to_be_visible)
    expect(participant.locator("#submit")).to_be_disabled()  # nothing pre-selected
    expect(participant.locator("#value")).to_have_text("?")
    participant.locator("#scale").fill(f"{value:.2f}")
    for _ in range(nudges):
        participant.click("#plus")
    participant.click("#submit")
    expect(participant.locator("#confirm-rating")).to_be_visible()
    participant.click("#confirm-submit")


def require_tickets(server: LabServer) -> None:
    """Mark the rest of the test as expected to fail while the server has no ``POST
    /api/tickets`` (issue 9 item 2, from the API branch): the console downloads and the live
    stream open only with a ticket now. Runs in full once the server has the route."""
    status, body = server.request("POST", "/api/tickets", {"path": "/api/live"}, token=SECRET)
    if status in (404, 405):
        pytest.xfail(f"server has no POST /api/tickets yet ({status} {body}); lands with issue 9")
    assert status == 201, (status, body)
