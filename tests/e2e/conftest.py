"""A real server (subprocess, simulated device, 0.3 s trials) for each test, and one Chromium."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, sync_playwright

from tests.utils.browser import launch
from tests.utils.server import LabServer

DIST = Path(__file__).resolve().parents[2] / "frontend" / "dist" / "index.html"


@pytest.fixture
def server(tmp_path: Path) -> Iterator[LabServer]:
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    with LabServer(tmp_path, 0.3) as running:
        yield running


@pytest.fixture
def quick_server(tmp_path: Path) -> Iterator[LabServer]:
    """0.1 s trials: for driving a whole 54-trial session."""
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    with LabServer(tmp_path, 0.1) as running:
        yield running


@pytest.fixture
def long_server(tmp_path: Path) -> Iterator[LabServer]:
    """30 s trials: long enough to look at (and stop) a running trial."""
    if not DIST.exists():
        raise RuntimeError("frontend not built: cd frontend && npm ci && npm run build")
    with LabServer(tmp_path, 30.0) as running:
        yield running


@pytest.fixture(scope="package")
def browser() -> Iterator[Browser]:
    """One Chromium for all the browser tests (a start costs a second or more); each test opens
    its own contexts, closed after it (:func:`closed_contexts`), so no state is shared."""
    with sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()


@pytest.fixture(autouse=True)
def closed_contexts(browser: Browser) -> Iterator[None]:
    """After each test, close the browser contexts it opened: their pages stop (no page of an
    earlier test keeps polling its stopped server) and the next test starts with none."""
    assert browser.contexts == [], "a browser context outlived its test"
    yield
    for context in browser.contexts:
        context.close()
