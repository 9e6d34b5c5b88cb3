"""Reloading both screens mid-session, and a rating sent through a dropped network."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import (
    create_session,
    open_console,
    open_participant,
    rate,
    soon,
    start_trial,
)
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e


def test_reload_in_the_middle_of_a_session(browser: Browser, server: LabServer) -> None:
    console = open_console(browser, server, landscape=False)
    participant = open_participant(browser, server, create_session(console, "P11"))
    for value in (1.5, 2.5):
        start_trial(console)
        rate(participant, value)
        expect(participant.locator("#waiting-text")).to_contain_text("Saved ✓")
    start_trial(console)
    soon(expect(participant.locator("#rating")).to_be_visible)

    # Both tablets reload while trial 3 awaits its rating: the state comes from the server.
    participant.reload()
    console.reload()
    expect(participant.locator("#rating")).to_be_visible(timeout=15_000)
    expect(participant.locator("#rating-title")).to_contain_text("Trial 3")
    expect(participant.locator("#submit")).to_be_disabled()
    expect(console.locator("#run")).to_be_visible(timeout=15_000)
    expect(console.locator("#trial-title")).to_have_text("Trial 3 of 54")
    expect(console.locator("#rating-state")).to_have_text("Awaiting rating…")
    expect(console.locator("#progress-text")).to_have_text("2 of 54 done")
    screenshot(console, "console_after_reload_portrait")
    rate(participant, 2.0)
    soon(expect(console.locator("#rating-state")).to_have_text, "Trial 3: rated 2.00")

    # Void the trial just rated, with a reason, and note why: the console acts on trial 3.
    expect(console.locator("#acts-on")).to_have_text("Trial 3 (rated)")
    console.fill("#note", "participant sneezed during the trial")
    console.click("#save-note")
    expect(console.locator("#message")).to_contain_text("note saved")
    console.click("#void")
    expect(console.locator("#confirm-dialog")).to_be_visible()
    console.fill("#reason", "sneeze")
    console.click("#confirm-ok")
    expect(console.locator("#trials tr").nth(2)).to_contain_text("voided", timeout=10_000)
    trial = server.get("/api/sessions", token=SECRET)[0]["trials"][2]
    assert (trial["status"], trial["reason"]) == ("voided", "sneeze")
    assert [n["text"] for n in trial["notes"]] == ["participant sneezed during the trial"]
    screenshot(console, "console_after_void")


def test_a_rating_survives_a_dropped_network(browser: Browser, server: LabServer) -> None:
    console = open_console(browser, server)
    participant = open_participant(browser, server, create_session(console, "P12"))
    start_trial(console)
    soon(expect(participant.locator("#rating")).to_be_visible)
    participant.locator("#scale").fill("2.35")
    participant.click("#submit")
    participant.context.set_offline(True)
    participant.click("#confirm-submit")
    expect(participant.locator("#save-state")).to_contain_text("retrying", timeout=15_000)
    expect(participant.locator("#net")).to_be_visible()
    screenshot(participant, "participant_offline_saving")
    # Not saved while offline: the server has no rating yet, and the screen does not claim one.
    session = server.get("/api/sessions", token=SECRET)[0]
    assert session["done_trials"] == 0
    expect(participant.locator("#waiting-text")).not_to_contain_text("Saved")
    # A reload while offline would lose the page, but the pending rating is in localStorage:
    participant.context.set_offline(False)
    expect(participant.locator("#waiting-text")).to_contain_text(
        "Saved ✓ Your rating 2.35", timeout=20_000
    )
    soon(expect(console.locator("#rating-state")).to_have_text, "Trial 1: rated 2.35")
    session = server.get("/api/sessions", token=SECRET)[0]
    assert session["done_trials"] == 1
    assert [t["rating"] for t in session["trials"] if t["rating"] is not None] == [2.35]
