"""A page of another site, in a real Chromium, tries to drive a real lab server on loopback.

The page (served by a second HTTP server on another port, so another origin) sends what any
web page can send without the user noticing: a ``no-cors`` fetch POST that would latch the
e-stop, an auto-submitted form that would clear faults, and a WebSocket to the live stream.
On the unguarded server all three worked (issue 9, item 1).
"""

from __future__ import annotations

import functools
import http.server
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

from tests.utils.browser import launch
from tests.utils.server import SECRET, LabServer

EVIL_PAGE = """<!doctype html><html><body>
<form id="f" method="post" action="{lab}/api/device/faults/clear" target="sink"
      enctype="text/plain"><input name='{{"x":' value='1}}'></form>
<iframe name="sink"></iframe>
<script>
const results = {{}};
fetch("{lab}/api/device/estop", {{method: "POST", mode: "no-cors", body: "{{}}",
  headers: {{"Content-Type": "text/plain"}}}})
  .then(() => results.fetch = "sent", () => results.fetch = "failed");
const ws = new WebSocket("{ws}/api/live");
ws.onmessage = () => {{ results.ws = "telemetry"; ws.close(); }};
ws.onerror = () => {{ results.ws = results.ws || "refused"; }};
document.getElementById("f").submit();
window.results = results;
</script></body></html>"""


@pytest.fixture
def evil_site(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    folder = tmp_path / "evil"
    folder.mkdir()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(folder))
    site = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=site.serve_forever, daemon=True)
    thread.start()
    try:
        yield folder, f"http://127.0.0.1:{site.server_address[1]}"
    finally:
        site.shutdown()
        site.server_close()


def test_a_foreign_page_cannot_estop_clear_faults_or_watch(
    tmp_path: Path, evil_site: tuple[Path, str]
) -> None:
    folder, evil_url = evil_site
    (tmp_path / "lab").mkdir()
    with LabServer(tmp_path / "lab", 0.3, "--log-level", "info") as lab:
        page_text = EVIL_PAGE.format(lab=lab.url, ws=lab.url.replace("http://", "ws://"))
        (folder / "index.html").write_text(page_text, encoding="utf-8")
        with sync_playwright() as playwright:
            browser = launch(playwright)
            try:
                page = browser.new_page()
                page.goto(evil_url + "/index.html")
                page.wait_for_function(
                    "window.results && window.results.fetch && window.results.ws", timeout=15_000
                )
                results = page.evaluate("window.results")
            finally:
                browser.close()
        device = lab.get("/api/device", token=SECRET)
    log = "".join(lab.output)
    assert results["fetch"] == "sent"  # a no-cors request is sent; its effect is what counts
    assert results["ws"] == "refused"
    assert device["estopped"] is False
    assert '"POST /api/device/estop HTTP/1.1" 403' in log
    assert '"POST /api/device/faults/clear HTTP/1.1" 403' in log
