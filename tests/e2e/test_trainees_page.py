"""The instructor's Trainees page in Chromium (issue 13): a seeded history of three trainees
across four sessions; the page shows each trainee's confusion matrix, accuracy per truth and
learning curve, and ranks the class's confused cases, all matching the answers given."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.e2e.conftest import DIST
from tests.e2e.pages import open_console
from tests.training.seed import Seeded, seed_class
from tests.utils.browser import screenshot
from tests.utils.server import LabServer

pytestmark = pytest.mark.e2e


@pytest.fixture
def seeded(tmp_path: Path) -> Iterator[tuple[LabServer, Seeded]]:
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    history = seed_class(tmp_path / "crepitus.sqlite3", trainees=3, sessions=4)
    with LabServer(tmp_path, 0.3) as running:
        yield running, history


def _matrix(history: Seeded, trainee: str, question: str, levels: list[str]) -> list[list[int]]:
    counts = Counter(
        (g.truth, g.answer) for g in history.answers
        if g.trainee == trainee and g.question == question
    )
    return [[counts[(truth, answer)] for answer in levels] for truth in levels]


def test_the_trainees_page_shows_each_trainees_confusion_matrix(
    browser: Browser, seeded: tuple[LabServer, Seeded]
) -> None:
    server, history = seeded
    console = open_console(browser, server)
    console.click("#trainees-open")
    listing = console.locator("#trainee-list tbody tr")
    expect(listing).to_have_count(3, timeout=30_000)
    expect(listing.nth(0)).to_contain_text("TR01")
    expect(listing.nth(0).locator("td").nth(1)).to_have_text("4")  # sessions
    levels = ["present", "absent"]
    for index, trainee in enumerate(("TR01", "TR02", "TR03")):
        if index:
            listing.nth(index).click()
        detail = console.locator(f'#trainee-detail[data-trainee="{trainee}"]')
        expect(detail).to_be_visible(timeout=15_000)
        rows = detail.locator('table[data-confusion="crepitus"] tbody tr')
        expect(rows).to_have_count(2)
        expected = _matrix(history, trainee, "crepitus", levels)
        for r, truth in enumerate(levels):
            expect(rows.nth(r)).to_have_text(
                "".join([truth, *(str(n) for n in expected[r])]), use_inner_text=False
            )
        # Accuracy per truth: right of all answers with that truth.
        mine = [g for g in history.answers if g.trainee == trainee and g.question == "crepitus"]
        present = [g for g in mine if g.truth == "present"]
        line = detail.locator("#per-truth tbody tr").filter(has_text="present").first
        expect(line.locator("td").nth(2)).to_have_text(str(len(present)))
        expect(line.locator("td").nth(3)).to_have_text(
            str(sum(g.answer == g.truth for g in present))
        )
        expect(detail.locator("svg.curve circle")).to_have_count(4)
        if index == 0:
            screenshot(console, "trainees_page")
    # The class view: every (case, question) ranked by how often it was answered wrongly.
    wrong: Counter[tuple[str, str]] = Counter()
    seen: Counter[tuple[str, str]] = Counter()
    for g in history.answers:
        seen[(g.case, g.question)] += 1
        wrong[(g.case, g.question)] += not g.right
    ranked = console.locator("#confused-cases tbody tr")
    expect(ranked).to_have_count(len(seen))
    shown = [
        (cells[0], cells[1], int(cells[3]), cells[4])
        for cells in (row.split("\t") for row in ranked.all_inner_texts())
    ]
    assert [(c, q, n) for c, q, n, _ in shown] == sorted(
        ((c, q, seen[(c, q)]) for c, q in seen),
        key=lambda item: (-wrong[item[:2]] / seen[item[:2]], -item[2], item[0], item[1]),
    )
    for case, question, n, rate in shown:
        assert rate == f"{round(100 * wrong[(case, question)] / n)} %"
