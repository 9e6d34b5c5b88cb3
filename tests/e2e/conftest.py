"""A real server (subprocess, simulated device, 0.3 s trials) and Chromium for each test."""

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


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()
