"""A threshold session in real Chromium against a real server (issue 14, items 3 and 4).

The console creates a session of a small threshold design; each two-interval trial is started
from the console; the tablet shows which interval is live ("First", "Pause", "Second") and then
the design's question with two buttons; one answer is given while the tablet is offline (the
pending-answer path keeps and re-sends it). The console's threshold card then shows the QUEST+
posterior after every answer, with the estimate marked.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.e2e.conftest import DIST
from tests.e2e.pages import open_console, open_participant, soon, start_trial
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer
from tests.utils.threshold_lab import THRESHOLD_QUICK, threshold_experiments

pytestmark = pytest.mark.e2e

BUDGET = 3
# Each interval's length (the design's trial_seconds) and the pause: the tablet polls every
# 0.3 s, so each segment is seen several times over, even across a stall of a second.
INTERVAL_S = 2.0
PAUSE_S = 1.6

#: Records every segment the tablet shows, in order (the screen polls; a test would miss a
#: segment between two of its own looks).
WATCH_SEGMENTS = """() => {
  window.seenSegments = [];
  const name = document.getElementById("interval-name");
  new MutationObserver(() => {
    const s = name.dataset.segment;
    const seen = window.seenSegments;
    if (s && seen[seen.length - 1] !== s) seen.push(s);
  }).observe(name, { attributes: true, attributeFilter: ["data-segment"] });
}"""


@pytest.fixture
def threshold_server(tmp_path: Path) -> Iterator[LabServer]:
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    data = tmp_path / "data"
    data.mkdir()
    experiments = threshold_experiments(
        tmp_path / "experiments", budget=BUDGET, trial_seconds=INTERVAL_S, pause_seconds=PAUSE_S
    )
    with LabServer(data, 0.3, "--experiments", str(experiments)) as running:
        yield running


def run_trial(console: Page, tablet: Page, answer: str, offline: bool = False) -> None:
    tablet.evaluate("() => { window.seenSegments = []; }")
    start_trial(console)
    soon(expect(tablet.locator("#trial")).to_be_visible)
    soon(expect(tablet.locator("#choice")).to_be_visible)
    assert tablet.evaluate("() => window.seenSegments") == ["first", "pause", "second"]
    expect(tablet.locator("#choice-title")).to_have_text("Which was stronger?")
    if offline:
        tablet.context.set_offline(True)
    tablet.click(f"#choice-{answer}")
    expect(tablet.locator("#choice-first")).to_be_disabled()  # one answer per trial
    if offline:
        expect(tablet.locator("#choice-state")).to_contain_text("retrying", timeout=15_000)
        tablet.context.set_offline(False)
    soon(expect(tablet.locator("#waiting-text")).to_contain_text, f"You chose the {answer}")


def test_a_threshold_session_runs_through_both_screens_to_the_posterior(
    browser: Browser, threshold_server: LabServer
) -> None:
    server = threshold_server
    console = open_console(browser, server)
    console.select_option("#experiment", THRESHOLD_QUICK)
    console.fill("#participant", "P31")
    console.click("#create")
    code = console.locator("#pair-code")
    expect(code).not_to_have_text("––––––", timeout=15_000)
    tablet = open_participant(browser, server, code.inner_text().replace(" ", ""))
    tablet.evaluate(WATCH_SEGMENTS)
    card = console.locator("#posterior-card")
    expect(card).to_be_visible(timeout=15_000)
    expect(console.locator("#adaptive-card")).to_be_hidden()  # the optimize card is not it
    try:
        for n, answer in enumerate(["second", "first", "second"]):
            run_trial(console, tablet, answer, offline=n == 1)
            answers = expect(console.locator("#posterior-map")).to_have_attribute
            soon(answers, "data-answers", str(n + 1))
    except AssertionError:
        screenshot(tablet, "threshold-tablet")
        screenshot(console, "threshold-console")
        raise
    soon(expect(tablet.locator("#done")).to_be_visible)
    sid = server.get("/api/sessions", token=SECRET)[0]["id"]
    posterior = server.get(f"/api/sessions/{sid}/adaptive/posterior", token=SECRET)
    assert [h["chosen"] for h in posterior["history"]] == ["second", "first", "second"]
    expect(console.locator("#posterior-estimate")).to_contain_text(f"after {BUDGET}/{BUDGET}")
    expect(console.locator("#posterior-history li")).to_have_count(BUDGET)
    x = console.locator("#posterior-map").get_attribute("data-estimate-x")
    assert x is not None and float(x) > 0
    # stored once each, in order, despite the offline retry
    trials = server.get(f"/api/sessions/{sid}", token=SECRET)["trials"]
    assert [t["rating"] for t in trials if t["status"] == "rated"] == [2.0, 1.0, 2.0]
    # the reveal shows both stimuli of the last trial, each with its role, not the comparison alone
    last = posterior["trials"][-1]
    console.click("#reveal")
    rows = console.locator("#params dd")
    first_role = "(comparison)" if last["comparison_first"] else "(reference)"
    second_role = "(reference)" if last["comparison_first"] else "(comparison)"
    expect(rows.nth(0)).to_contain_text(f"{posterior['parameter']} = ", timeout=15_000)
    expect(rows.nth(0)).to_contain_text(first_role)
    expect(rows.nth(2)).to_contain_text(second_role)
    expect(console.locator("#params dt").nth(3)).to_have_text("Δ")
