"""The console's heat map of an adaptive session, in real Chromium (issue 14, item 4).

An adaptive session is created on the console; trials are run and rated through the API (as
the console's buttons and the tablet do). The console shows the surrogate card only for the
adaptive session, redraws the canvas after each answer, marks the incumbent where the API's
incumbent lies, and switches axes and layers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.e2e.pages import create_session, open_console
from tests.utils.adaptive_lab import QUICK, Lab, adaptive_experiments
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e

PIXEL = """([x, y]) => {
  const canvas = document.getElementById("heatmap");
  const ratio = canvas.width / canvas.clientWidth;
  const at = (v) => Math.round(v * ratio);
  const data = canvas.getContext("2d").getImageData(at(x), at(y), 1, 1).data;
  return [data[0], data[1], data[2], data[3]];
}"""


@pytest.fixture
def adaptive_server(tmp_path: Path) -> Iterator[LabServer]:
    data = tmp_path / "data"
    data.mkdir()
    experiments = adaptive_experiments(tmp_path / "experiments", budget=8, initial_trials=3)
    with LabServer(data, 0.2, "--experiments", str(experiments)) as running:
        yield running


def incumbent_pixel(page: Page) -> tuple[float, float]:
    canvas = page.locator("#heatmap")
    x = canvas.get_attribute("data-incumbent-x")
    y = canvas.get_attribute("data-incumbent-y")
    assert x is not None and y is not None
    return float(x), float(y)


def test_the_console_draws_the_posterior_and_marks_the_incumbent(
    browser: Browser, adaptive_server: LabServer
) -> None:
    console = open_console(browser, adaptive_server)
    create_session(console, "P21", QUICK)
    card = console.locator("#adaptive-card")
    expect(card).to_be_visible(timeout=15_000)
    expect(console.locator("#heat-incumbent")).to_contain_text("after the first answer")
    sid = adaptive_server.get("/api/sessions", token=SECRET)[0]["id"]
    lab = Lab(adaptive_server, sid)
    for _ in range(4):
        lab.one_trial()
    canvas = console.locator("#heatmap")
    expect(canvas).to_be_visible(timeout=15_000)
    expect(canvas).to_have_attribute("data-answers", "4", timeout=15_000)
    expect(console.locator("#heat-incumbent")).to_contain_text("after 4/8 answers")
    # the cross sits where the API's incumbent is, in the default axes (T_smax × J)
    surface = adaptive_server.get(
        f"/api/sessions/{sid}/adaptive/surface?x=T_smax&y=J&points=24", token=SECRET
    )
    box = canvas.bounding_box()
    assert box is not None
    width, height = box["width"], box["height"]
    x_values, y_values = surface["x_values"], surface["y_values"]
    best = surface["incumbent"]["stimulus"]
    fx = (best["T_smax"] - x_values[0]) / (x_values[-1] - x_values[0])
    fy = math.log(best["J"] / y_values[0]) / math.log(y_values[-1] / y_values[0])
    ix, iy = incumbent_pixel(console)
    assert ix == pytest.approx(52 + fx * (width - 64), abs=1.0)
    assert iy == pytest.approx(10 + (1 - fy) * (height - 44), abs=1.0)
    centre = console.evaluate(PIXEL, [ix, iy])
    assert centre[:3] == [0, 0, 0] and centre[3] == 255  # the black stroke of the cross
    # the map itself is painted: opaque viridis cells away from the marks, not all one colour
    cells = [console.evaluate(PIXEL, [52 + f * (width - 64), 10 + g * (height - 44)])
             for f in (0.1, 0.5, 0.9) for g in (0.1, 0.5, 0.9)]  # fmt: skip
    assert all(c[3] == 255 for c in cells)
    assert len({tuple(c) for c in cells}) > 1
    screenshot(console, "adaptive-heatmap-mean")
    # one more answer redraws it; then other axes and the SD layer
    lab.one_trial()
    expect(canvas).to_have_attribute("data-answers", "5", timeout=15_000)
    console.select_option("#heat-x", "T_k")
    console.select_option("#heat-layer", "sd")
    expect(console.locator("#heat-note")).to_contain_text("posterior SD", timeout=15_000)
    expect(console.locator("#heat-note")).to_contain_text("T_smax = ")
    screenshot(console, "adaptive-heatmap-sd")


def test_a_grid_session_shows_no_surrogate(browser: Browser, adaptive_server: LabServer) -> None:
    console = open_console(browser, adaptive_server)
    with console.expect_response(lambda r: r.url.endswith("/adaptive")) as asked:
        create_session(console, "P22", "crepitus_rating")
    assert asked.value.status == 404
    expect(console.locator("#run")).to_be_visible()
    expect(console.locator("#adaptive-card")).to_be_hidden()
