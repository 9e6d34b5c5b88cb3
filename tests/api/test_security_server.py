"""The web guards against a real ``crepitus serve`` (uvicorn), as an attacker meets them.

Real sockets: a foreign Origin and a rebinding Host on raw requests, a WebSocket from a foreign
page, a 100 MB body that must not be read, a flood of wrong pairing codes from another address
(127.0.0.2, with forged X-Forwarded-For), and the access log of the server process.
"""

from __future__ import annotations

import asyncio
import http.client
import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import websockets

from tests.utils.server import SECRET, LabServer

EVIL = "https://evil.example"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LabServer]:
    mp = pytest.MonkeyPatch()
    mp.setenv("CREPITUS_PAIRING_ATTEMPTS_PER_MINUTE", "3")
    try:
        with LabServer(tmp_path_factory.mktemp("sec"), 0.3, "--log-level", "info") as running:
            yield running
    finally:
        mp.undo()


def _address(server: LabServer) -> tuple[str, int]:
    parts = urlsplit(server.url)
    assert parts.hostname and parts.port
    return parts.hostname, parts.port


def raw(
    server: LabServer,
    method: str,
    path: str,
    headers: dict[str, str],
    body: bytes | None = None,
    source: str | None = None,
) -> tuple[int, dict[str, object]]:
    host, port = _address(server)
    connection = http.client.HTTPConnection(
        host, port, timeout=10, source_address=(source, 0) if source else None
    )
    try:
        connection.putrequest(method, path, skip_host="Host" in headers)
        for name, value in headers.items():
            connection.putheader(name, value)
        if body is not None:
            connection.putheader("Content-Length", str(len(body)))
        connection.endheaders(body)
        response = connection.getresponse()
        return response.status, json.loads(response.read() or b"{}")
    finally:
        connection.close()


def test_a_foreign_page_cannot_clear_faults_and_a_rebinding_host_reads_nothing(
    server: LabServer,
) -> None:
    status, body = raw(server, "POST", "/api/device/faults/clear", {"Origin": EVIL})
    assert status == 403 and body["error"] == "cross_origin"
    status, body = raw(
        server,
        "POST",
        "/api/device/faults/clear",
        {"Origin": EVIL, "Content-Type": "application/x-www-form-urlencoded"},
        b"a=1",
    )
    assert status == 403
    host, port = _address(server)
    status, body = raw(server, "GET", "/api/sessions", {"Host": f"rebind.evil.example:{port}"})
    assert status == 400 and body["error"] == "invalid_host"
    status, _ = raw(server, "GET", "/api/sessions", {"Host": f"{host}:{port}"})
    assert status == 200
    status, _ = raw(server, "POST", "/api/device/faults/clear", {"Origin": server.url})
    assert status == 200


def test_a_websocket_from_a_foreign_page_is_refused(server: LabServer) -> None:
    url = server.url.replace("http://", "ws://") + "/api/live"

    async def attempt(origin: str) -> str:
        try:
            async with websockets.connect(url, origin=origin, open_timeout=10) as ws:  # type: ignore[arg-type]
                return json.loads(await ws.recv())["type"]  # type: ignore[no-any-return]
        except websockets.InvalidStatus as refused:
            return f"refused {refused.response.status_code}"

    assert asyncio.run(attempt(EVIL)) == "refused 403"
    assert asyncio.run(attempt(server.url)) == "telemetry"


def test_a_100_mb_body_is_refused_without_being_read(server: LabServer) -> None:
    host, port = _address(server)
    netloc = f"{host}:{port}".encode()
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(
            b"POST /api/pair HTTP/1.1\r\nHost: " + netloc + b"\r\nOrigin: " + server.url.encode()
            + b"\r\nContent-Type: application/json\r\nContent-Length: 100000000\r\n\r\n"
            + b" " * 100_000
        )  # fmt: skip
        started = time.monotonic()
        head = sock.recv(4096)
    assert head.startswith(b"HTTP/1.1 413"), head[:200]
    assert time.monotonic() - started < 5.0
    # Chunked, never finished: the answer comes once the limit is passed, not at the end.
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(
            b"POST /api/pair HTTP/1.1\r\nHost: " + netloc + b"\r\nOrigin: " + server.url.encode()
            + b"\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
        )  # fmt: skip
        chunk = b" " * 16384
        for _ in range(8):  # 128 KiB > the 64 KiB default, and no final 0-chunk
            sock.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        head = sock.recv(4096)
    assert head.startswith(b"HTTP/1.1 413"), head[:200]


def test_a_flood_of_wrong_codes_from_another_peer_does_not_lock_the_tablet_out(
    server: LabServer,
) -> None:
    status, session = server.request(
        "POST", "/api/sessions", {"experiment": "crepitus_rating", "participant": "P01"}, SECRET
    )
    assert status == 201
    status, pairing = server.request("POST", f"/api/sessions/{session['id']}/pairing", {}, SECRET)
    assert status == 201
    statuses = []
    # From 127.0.0.1, which uvicorn would trust as a proxy by default, the attacker forges
    # X-Forwarded-For to look like 20 clients (on the old server: past the global cap of 18).
    for n in range(20):
        status, _ = raw(
            server,
            "POST",
            "/api/pair",
            {
                "Origin": server.url,
                "Content-Type": "application/json",
                "X-Forwarded-For": f"10.0.0.{n}",
            },
            json.dumps({"code": "WRONG2"}).encode(),
        )
        statuses.append(status)
    assert statuses[:3] == [401, 401, 401]
    assert set(statuses[3:]) == {429}  # X-Forwarded-For is not believed: one peer, one limit
    status, paired = raw(
        server,
        "POST",
        "/api/pair",
        {"Origin": server.url, "Content-Type": "application/json"},
        json.dumps({"code": pairing["code"]}).encode(),
        source="127.0.0.2",  # the tablet: another peer
    )
    assert status == 200, paired
    assert paired["session_id"] == session["id"]


def test_the_access_log_never_shows_tokens_or_tickets(tmp_path: Path) -> None:
    with LabServer(tmp_path, 0.3, "--log-level", "info") as running:
        raw(running, "GET", "/api/health?token=SEKRET-TOKEN-123&x=1", {})
        raw(running, "GET", "/api/report/r.html?ticket=TICKET-456", {})
        raw(running, "GET", "/api/whoami", {"Authorization": f"Bearer {SECRET}"})
        url = running.url.replace("http://", "ws://") + "/api/live?ticket=WS-TICKET-789"

        async def live() -> None:
            async with websockets.connect(url, origin=running.url) as ws:  # type: ignore[arg-type]
                with pytest.raises(websockets.ConnectionClosedError):  # an unknown ticket
                    await ws.recv()

        asyncio.run(live())
    log = "".join(running.output)
    assert "/api/health?token=[redacted]" in log  # the access log is on, and redacted
    for secret in ("SEKRET-TOKEN-123", "TICKET-456", "WS-TICKET-789"):
        assert secret not in log
    assert log.count(SECRET) == 0 or "experimenter secret" not in log
