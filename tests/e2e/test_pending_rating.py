"""A rating confirmed while the tablet's pairing ends (401) is kept, survives pairing again, and
is then stored once (issue 9 item 9, the participant screen's half).

The participant token's lifetime is cut to a few seconds (``CREPITUS_PARTICIPANT_TOKEN_TTL_S``),
so the server itself answers 401 once it has run out: the same as after a lost pairing.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.e2e.conftest import DIST
from tests.e2e.pages import TABLET_PORTRAIT, await_rating_screen, open_console, start_trial
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = [pytest.mark.e2e, pytest.mark.realtime]  # waits for a real expiry

TOKEN_TTL_S = 8.0


@pytest.fixture
def short_token_server(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[LabServer]:
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    monkeypatch.setenv("CREPITUS_PARTICIPANT_TOKEN_TTL_S", str(TOKEN_TTL_S))
    with LabServer(tmp_path, 0.3) as running:
        yield running


def pair(page: Page, code: str) -> float:
    """Enter ``code`` on the tablet; returns when the server says its token expires (Unix s)."""
    page.fill("#code", code)
    with page.expect_response(lambda r: r.url.endswith("/api/pair")) as answer:
        page.click("#pair-button")
    assert answer.value.status == 200, answer.value.text()
    expires_at: float = answer.value.json()["expires_at"]
    return expires_at


def kept_ratings(page: Page) -> list[str]:
    return page.evaluate(
        "Object.keys(localStorage).filter((k) => k.startsWith('crepitus.pending_rating.'))"
    )


def test_a_pending_rating_survives_a_401_and_pairing_again(
    browser: Browser, short_token_server: LabServer
) -> None:
    server = short_token_server
    console = open_console(browser, server)
    console.fill("#participant", "P51")
    console.click("#create")
    code = console.locator("#pair-code")
    expect(code).not_to_have_text("––––––", timeout=15_000)
    first_code = code.inner_text().replace(" ", "")
    participant = browser.new_context(viewport=TABLET_PORTRAIT, has_touch=True).new_page()
    participant.goto(f"{server.url}/participant")
    expires_at = pair(participant, first_code)
    expect(participant.locator("#waiting")).to_be_visible(timeout=15_000)

    start_trial(console)
    await_rating_screen(participant, console, server)
    assert time.time() < expires_at, "the token ran out before the rating screen; raise TTL"
    participant.locator("#scale").fill("2.35")
    participant.click("#submit")
    participant.context.set_offline(True)
    participant.click("#confirm-submit")
    expect(participant.locator("#save-state")).to_contain_text("retrying", timeout=15_000)
    assert len(kept_ratings(participant)) == 1

    # The token runs out while the rating waits (the deadline is the subject here), then the
    # network comes back: the server answers 401, and the tablet asks to pair, keeping it.
    time.sleep(max(0.0, expires_at - time.time()) + 0.3)
    participant.context.set_offline(False)
    expect(participant.locator("#pair")).to_be_visible(timeout=15_000)
    expect(participant.locator("#pair-error")).to_contain_text(
        "Your rating 2.35 is kept and is sent once paired"
    )
    screenshot(participant, "participant_unpaired_rating_kept")
    participant.reload()  # still kept, and still said, after a reload
    expect(participant.locator("#pair-error")).to_contain_text("is kept and is sent once paired")
    assert len(kept_ratings(participant)) == 1
    sid = server.get("/api/sessions", token=SECRET)[0]["id"]
    assert server.get(f"/api/sessions/{sid}", token=SECRET)["done_trials"] == 0

    # Pairing again with a new code does not clear it: it is sent, with the same key, once.
    shown = code.inner_text()
    console.click("#new-code")
    expect(code).not_to_have_text(shown, timeout=15_000)
    pair(participant, code.inner_text().replace(" ", ""))
    expect(participant.locator("#waiting-text")).to_contain_text(
        "Saved ✓ Your rating 2.35", timeout=15_000
    )
    expect(console.locator("#rating-state")).to_have_text("Trial 1: rated 2.35", timeout=15_000)
    assert kept_ratings(participant) == []
    session = server.get(f"/api/sessions/{sid}", token=SECRET)
    assert session["done_trials"] == 1
    assert [t["rating"] for t in session["trials"] if t["rating"] is not None] == [2.35]
    audit = server.get(f"/api/sessions/{sid}/audit", token=SECRET)
    assert [e["action"] for e in audit].count("submit_rating") == 1, audit
