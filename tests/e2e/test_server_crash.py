"""The server is killed (SIGKILL) while the participant's rating is in flight, and restarted on
the same port and data folder: the same tablet, still paired, re-sends the rating by itself and
the store holds it once (issue 9, item 9, the end-to-end half).

"In flight" is made deterministic with ``page.route``: the tablet's ``POST
/api/participant/ratings`` is held while the server is killed, and then either

- ``lost_before_commit``: let through to the dead port, so the request never reaches a server, or
- ``lost_after_commit``: sent on to the live server, which commits it, then the server is killed
  and the tablet sees the connection reset, never having heard that its rating was saved.

Either way the tablet must keep the rating, re-send it with the same idempotency key once the
server is back, and the store must then hold exactly one rating (and one ``submit_rating``).
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, Request, Route, expect

from tests.e2e.pages import (
    await_rating_screen,
    create_session,
    open_console,
    open_participant,
    start_trial,
)
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer
from tests.utils.waiting import wait_for

pytestmark = pytest.mark.e2e

RATINGS = "**/api/participant/ratings"
STATE = "**/api/participant/state"
TOKEN_STORE = "crepitus.participant_token"

# Set when the pairing screen is shown at any time after it is installed: the tablet must never
# be asked to pair again.
WATCH_PAIRING = """() => {
  window.__pairingShown = false;
  const pair = document.getElementById("pair");
  const look = () => { if (!pair.hidden) window.__pairingShown = true; };
  new MutationObserver(look).observe(pair, { attributes: true, attributeFilter: ["hidden"] });
  look();
}"""


def kept_ratings(page: Page) -> list[str]:
    """The tablet's pending (unacknowledged) ratings, by their localStorage keys."""
    keys: list[str] = page.evaluate(
        "Object.keys(localStorage).filter((k) => k.startsWith('crepitus.pending_rating.'))"
    )
    return keys


@pytest.mark.parametrize("moment", ["lost_before_commit", "lost_after_commit"])
def test_a_rating_in_flight_when_the_server_is_killed_is_resent_and_stored_once(
    browser: Browser, server: LabServer, moment: str
) -> None:
    console = open_console(browser, server)
    participant = open_participant(browser, server, create_session(console, "P61"))
    token = participant.evaluate(f"localStorage.getItem('{TOKEN_STORE}')")
    assert token, "pairing stored no token"
    participant.evaluate(WATCH_PAIRING)
    sent: list[dict[str, Any]] = []
    participant.on(
        "request",
        lambda r: sent.append(json.loads(r.post_data or "{}"))
        if r.method == "POST" and r.url.endswith("/api/participant/ratings")
        else None,
    )
    answers: list[dict[str, Any]] = []
    participant.on(
        "response",
        lambda r: answers.append({"status": r.status, **r.json()})
        if r.request.method == "POST" and r.url.endswith("/api/participant/ratings")
        else None,
    )
    committed: list[int] = []
    dying = False  # from the commit to the kill: the server is as good as dead

    def crash_in_flight(route: Route, request: Request) -> None:
        nonlocal dying
        if moment == "lost_before_commit":
            server.kill()
            route.continue_()  # to a closed port: the tablet gets a network error
        else:
            dying = True
            answer = route.fetch()  # reaches the live server, which commits the rating
            committed.append(answer.status)
            server.kill()
            dying = False
            route.abort("connectionreset")  # the answer never reaches the tablet

    def state_unless_dying(route: Route, request: Request) -> None:
        """A server killed right at its commit answers no state poll after it."""
        if dying:
            route.abort("connectionrefused")
        else:
            route.continue_()

    participant.route(RATINGS, crash_in_flight, times=1)
    participant.route(STATE, state_unless_dying)
    start_trial(console)
    await_rating_screen(participant, console, server)
    sid = server.get("/api/sessions", token=SECRET)[0]["id"]
    trial_id = server.get(f"/api/sessions/{sid}", token=SECRET)["trials"][0]["id"]
    participant.locator("#scale").fill("2.35")
    participant.click("#submit")
    participant.click("#confirm-submit")

    # The server is dead: the rating is kept and the screen says it is still being saved.
    expect(participant.locator("#save-state")).to_contain_text("retrying", timeout=15_000)
    assert server.process is not None and server.process.poll() is not None, "not killed"
    assert committed == ([] if moment == "lost_before_commit" else [200])
    expect(participant.locator("#rating")).to_be_visible()
    expect(participant.locator("#value")).to_have_text("2.35")
    expect(participant.locator("#waiting-text")).not_to_contain_text("Saved")
    assert len(kept_ratings(participant)) == 1
    participant.unroute(STATE)
    screenshot(participant, f"participant_server_killed_{moment}")

    # Restarted on the same port and data folder: the same page re-sends it by itself.
    server.restart()
    expect(participant.locator("#waiting-text")).to_contain_text(
        "Saved ✓ Your rating 2.35", timeout=20_000
    )
    expect(participant.locator("#net")).to_be_hidden()
    # After a commit whose answer was lost, the screen shows the server's saved rating from its
    # state at once; the kept copy goes only when the re-send is acknowledged.
    assert wait_for(lambda: kept_ratings(participant) == [] and bool(answers), timeout_s=15.0)
    assert [(a["status"], a["value"], a["saved"]) for a in answers] == [(200, 2.35, True)]
    assert answers[0]["duplicate"] is (moment == "lost_after_commit"), answers
    assert len(sent) >= 2, sent  # the first (lost) send and at least one re-send
    assert {s["idempotency_key"] for s in sent} == {sent[0]["idempotency_key"]}, sent
    assert {(s["trial_id"], s["value"]) for s in sent} == {(trial_id, 2.35)}, sent

    # Never asked to pair again: same token, the pairing screen never shown.
    assert participant.evaluate("window.__pairingShown") is False
    assert participant.evaluate(f"localStorage.getItem('{TOKEN_STORE}')") == token
    expect(participant.locator("#pair")).to_be_hidden()

    # Stored once: one rated trial, one rating, one submit_rating in the audit log.
    session = server.get(f"/api/sessions/{sid}", token=SECRET)
    rated = [(t["id"], t["rating"]) for t in session["trials"] if t["rating"] is not None]
    assert rated == [(trial_id, 2.35)], session["trials"][:3]
    assert session["done_trials"] == 1
    audit = server.get(f"/api/sessions/{sid}/audit", token=SECRET)
    submits = [e for e in audit if e["action"] == "submit_rating"]
    assert len(submits) == 1, audit
