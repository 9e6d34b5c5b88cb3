"""A complete 54-trial session driven through both screens in real Chromium."""

from __future__ import annotations

import csv
import io

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import (
    await_rating_screen,
    create_session,
    open_console,
    open_participant,
    rate,
    require_tickets,
    soon,
    start_trial,
)
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e


def chosen(i: int) -> float:
    """The rating given on trial i (0-based): sweeps the scale, then one + press."""
    return round(1.0 + (i * 7 % 40) * 0.05, 2)


def test_complete_session_through_both_screens(
    browser: Browser, quick_server: LabServer
) -> None:
    server = quick_server
    console = open_console(browser, server)
    code = create_session(console, "P07")
    screenshot(console, "console_setup_done")
    participant = open_participant(browser, server, code)
    screenshot(participant, "participant_waiting")
    expect(console.locator("#trial-title")).to_have_text("Trial 1 of 54")

    for i in range(54):
        start_trial(console)
        await_rating_screen(participant, console, server)
        if i == 0:
            expect(console.locator("#rating-state")).to_have_text("Awaiting rating…")
            screenshot(console, "console_awaiting_rating")
            screenshot(participant, "participant_rating_untouched")
        rate(participant, chosen(i), nudges=1)
        if i == 0:
            screenshot(participant, "participant_saved")
        expected = f"{chosen(i) + 0.05:.2f}"
        saved = participant.locator("#waiting-text")
        soon(expect(saved).to_contain_text, f"Saved ✓ Your rating {expected}", timeout=5_000)
        rated = f"Trial {i + 1}: rated {expected}"
        soon(expect(console.locator("#rating-state")).to_have_text, rated)
        if i == 26:
            console.click("#reveal")
            expect(console.locator("#params")).to_contain_text("T_smax")
            screenshot(console, "console_run_revealed")
            console.click("#reveal")
            expect(console.locator("#params")).to_be_hidden()

    expect(participant.locator("#done")).to_be_visible(timeout=15_000)
    expect(console.locator("#trial-title")).to_have_text("Session complete")
    expect(console.locator("#progress-text")).to_have_text("54 of 54 done")
    screenshot(console, "console_complete")
    screenshot(participant, "participant_done")

    # The export and the report open with single-use tickets, never the secret in the URL.
    require_tickets(server)
    with console.expect_download() as download_info:
        console.click("#export")
    download = download_info.value
    assert "?ticket=" in download.url and SECRET not in download.url, download.url
    text = download.path().read_text(encoding="utf-8") if download.path() else ""
    rows = list(csv.DictReader(io.StringIO(text)))
    assert download.suggested_filename.startswith("P07_crepitus_rating_")
    assert len(rows) == 54
    assert [float(r["rating"]) for r in rows] == [round(chosen(i) + 0.05, 2) for i in range(54)]
    assert {r["status"] for r in rows} == {"rated"}
    assert sorted({r["set"] for r in rows}) == ["1", "2"]

    # The analysis report of the finished session opens from the console.
    console.click("#report")
    link = console.locator("#report-link")
    expect(link).to_be_visible(timeout=120_000)
    with console.context.expect_page() as report_info:
        link.click()
    report = report_info.value
    report.wait_for_url("**/api/report/report.html?ticket=*", timeout=15_000)
    assert SECRET not in report.url
    report.wait_for_load_state()
    expect(report.locator("body")).to_contain_text("T_smax")
    screenshot(report, "analysis_report")
