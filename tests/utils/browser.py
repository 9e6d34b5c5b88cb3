"""Debian's Chromium under Playwright (never a downloaded browser), and screenshot helpers."""

from __future__ import annotations

import shutil
from pathlib import Path

from playwright.sync_api import Browser, Page, Playwright

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"


def launch(playwright: Playwright) -> Browser:
    if not CHROMIUM.exists():
        found = shutil.which("chromium")
        raise RuntimeError(
            f"{CHROMIUM} is missing (found: {found}); install it: apt-get install -y chromium "
            "(make setup-test does this)"
        )
    return playwright.chromium.launch(
        executable_path=str(CHROMIUM),
        args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
    )


def screenshot(page: Page, name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path
