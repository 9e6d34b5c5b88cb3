"""An experiment's own rating scale (0 to 10 in whole steps, its own anchors) reaches the
participant's screen and the console from the experiment file alone, with no code for it."""

from __future__ import annotations

import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.conftest import DIST
from tests.e2e.pages import (
    await_rating_screen,
    create_session,
    open_console,
    open_participant,
    start_trial,
)
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e

EXPERIMENTS = Path(__file__).resolve().parent / "experiments"
FILE = tomllib.loads((EXPERIMENTS / "zero_to_ten.toml").read_text(encoding="utf-8"))
SCALE = FILE["scale"]


@pytest.fixture
def ten_server(tmp_path: Path) -> Iterator[LabServer]:
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    with LabServer(tmp_path, 0.3, "--experiments", str(EXPERIMENTS)) as running:
        yield running


def test_a_zero_to_ten_scale_comes_from_the_experiment_file(
    browser: Browser, ten_server: LabServer
) -> None:
    server = ten_server
    console = open_console(browser, server)
    participant = open_participant(browser, server, create_session(console, "P90", FILE["name"]))
    sid = server.get("/api/sessions", token=SECRET)[0]["id"]

    # The API carries the file's scale to both screens.
    session_scale = server.get(f"/api/sessions/{sid}", token=SECRET)["scale"]
    assert (session_scale["min"], session_scale["max"], session_scale["step"]) == (
        SCALE["min"],
        SCALE["max"],
        SCALE["step"],
    )
    assert session_scale["decimals"] == 0
    assert [(a["value"], a["text"]) for a in session_scale["anchors"]] == sorted(
        (a["value"], a["text"]) for a in SCALE["anchors"]
    )

    start_trial(console)
    await_rating_screen(participant, console, server)
    slider = participant.locator("#scale")
    expect(slider).to_have_attribute("min", "0")
    expect(slider).to_have_attribute("max", "10")
    expect(slider).to_have_attribute("step", "1")
    expect(slider).to_have_attribute("aria-label", "rating from 0 to 10")
    expect(participant.locator("#plus")).to_have_attribute("aria-label", "higher by 1")
    anchors = participant.locator("#anchors li")
    highest_first = sorted(SCALE["anchors"], key=lambda a: -a["value"])
    expect(anchors).to_have_text([f"{a['value']}{a['text']}" for a in highest_first])
    expect(participant.locator("#scale-ticks span")).to_have_text(["0", "2", "4", "6", "8", "10"])
    expect(participant.locator("#value")).to_have_text("?")  # nothing pre-selected
    expect(participant.locator("#submit")).to_be_disabled()
    screenshot(participant, "participant_rating_zero_to_ten")

    slider.fill("7")
    expect(participant.locator("#value")).to_have_text("7")
    participant.click("#plus")
    expect(participant.locator("#value")).to_have_text("8")
    participant.click("#submit")
    expect(participant.locator("#confirm-value")).to_have_text("8")
    participant.click("#confirm-submit")
    expect(participant.locator("#waiting-text")).to_contain_text("Saved ✓ Your rating 8 is")
    expect(console.locator("#rating-state")).to_have_text("Trial 1: rated 8", timeout=15_000)
    expect(console.locator("#trials tr").nth(0).locator("td").nth(3)).to_have_text("8")

    # Second trial: one step down from the untouched middle (5) gives 4.
    start_trial(console)
    await_rating_screen(participant, console, server)
    expect(participant.locator("#value")).to_have_text("?")
    participant.click("#minus")
    expect(participant.locator("#value")).to_have_text("4")
    participant.click("#submit")
    participant.click("#confirm-submit")
    expect(participant.locator("#done")).to_be_visible(timeout=15_000)
    expect(console.locator("#rating-state")).to_have_text("Trial 2: rated 4", timeout=15_000)
    screenshot(console, "console_complete_zero_to_ten")

    trials = server.get(f"/api/sessions/{sid}", token=SECRET)["trials"]
    assert [t["rating"] for t in trials] == [8.0, 4.0]
