"""No page the server serves loads anything from another site: /docs uses the pinned local
Swagger UI (issue 9, item 8), and the pages run under their CSP without a violation."""

from __future__ import annotations

import re
from pathlib import Path

from fastapi.testclient import TestClient
from playwright.sync_api import sync_playwright

from tests.utils.browser import launch
from tests.utils.server import LabServer

PAGES = ("/", "/participant", "/observe", "/docs")
REFERENCE = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", re.IGNORECASE)


def test_no_served_page_references_another_site(client: TestClient) -> None:
    for page in PAGES:
        response = client.get(page)
        assert response.status_code == 200, page
        html = response.text
        assert "cdn." not in html and "unpkg" not in html and "jsdelivr" not in html, page
        for url in REFERENCE.findall(html):
            if url.startswith(("data:", "#")):
                continue
            assert url.startswith("/") and not url.startswith("//"), (page, url)
            assert client.get(url).status_code == 200, (page, url)
    assert client.get("/redoc").status_code == 404  # ReDoc has no local build: off
    bundle = client.get("/docs/assets/swagger-ui-bundle.js")
    assert bundle.headers["content-type"].startswith("text/javascript") or bundle.headers[
        "content-type"
    ].startswith("application/javascript")


def test_the_pages_and_docs_run_in_chromium_without_a_csp_violation(tmp_path: Path) -> None:
    with LabServer(tmp_path, 0.3) as server, sync_playwright() as playwright:
        browser = launch(playwright)
        try:
            page = browser.new_page()
            problems: list[str] = []
            page.on(
                "console",
                lambda m: problems.append(m.text) if m.type == "error" else None,
            )
            external: list[str] = []
            page.on(
                "request",
                lambda r: None if r.url.startswith((server.url, "data:", "ws://"))
                else external.append(r.url),
            )
            for path in ("/", "/participant", "/observe"):
                page.goto(server.url + path)
                page.wait_for_load_state("networkidle")
            page.goto(server.url + "/docs")
            page.wait_for_selector(".opblock", timeout=20_000)  # Swagger UI rendered the API
            assert page.get_by_text("/api/tickets", exact=True).count() >= 1
        finally:
            browser.close()
    violations = [p for p in problems if "Content Security Policy" in p]
    assert violations == []
    assert external == []
