"""The console's Surrogate card of a group-mode session, in real Chromium (issue 14, item 2):
the toggle between this participant's surface and the group's, and what the pool holds."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.pages import create_session, open_console
from tests.utils.adaptive_lab import Lab, adaptive_experiments, create_adaptive_session
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e

GROUP = "adaptive_group"


@pytest.fixture
def group_server(tmp_path: Path) -> Iterator[LabServer]:
    data = tmp_path / "data"
    data.mkdir()
    experiments = adaptive_experiments(
        tmp_path / "experiments", budget=6, initial_trials=2, name=GROUP, group=True
    )
    with LabServer(data, 0.2, "--experiments", str(experiments)) as running:
        yield running


def test_a_pooled_session_toggles_between_the_participants_and_the_groups_surface(
    browser: Browser, group_server: LabServer
) -> None:
    earlier = Lab(group_server, create_adaptive_session(group_server, "P31", GROUP), "e2e-one")
    for _ in range(2):
        earlier.one_trial()
    console = open_console(browser, group_server)
    create_session(console, "P32", GROUP)
    sessions = group_server.get("/api/sessions", token=SECRET)
    sid = next(s["id"] for s in sessions if s["participant"] == "P32")
    Lab(group_server, sid, "e2e-two").one_trial()
    canvas = console.locator("#heatmap")
    expect(canvas).to_have_attribute("data-answers", "3", timeout=20_000)
    toggle = console.locator("#heat-whose-label")
    expect(toggle).to_be_visible()
    incumbent = console.locator("#heat-incumbent")
    expect(incumbent).to_contain_text("This participant's incumbent after 1/6 answers")
    expect(incumbent).to_contain_text("3 answers from 2 participants (2 sessions)")
    expect(console.locator("#heat-note")).to_contain_text("this participant's surface")
    console.select_option("#heat-whose", "group")
    expect(console.locator("#heat-note")).to_contain_text("group surface:", timeout=15_000)
    expect(incumbent).to_contain_text("Group's incumbent after 1/6 answers")
    screenshot(console, "adaptive-heatmap-group")
