"""The web guards in process: Host, same-origin, JSON-only bodies, body limit, headers, 500s.

The real-server half (a real uvicorn, raw sockets, the access log) is test_security_server.py.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from backend.api.app import create_app
from backend.api.security import allowed_hosts, redact
from tests.utils.factories import create_session, experimenter_headers, make_settings

EVIL = "https://evil.example"


@pytest.fixture
def bare(tmp_path: Path) -> Iterator[TestClient]:
    """A client that sends no Origin by itself (as curl or a script would)."""
    app = create_app(make_settings(tmp_path))
    with TestClient(app) as client:
        yield client


def test_a_foreign_host_is_refused_before_anything_runs(bare: TestClient) -> None:
    # DNS rebinding: evil.example resolves to 127.0.0.1, the browser sends Host: evil.example.
    for method, path in (("GET", "/api/sessions"), ("GET", "/"), ("POST", "/api/device/estop")):
        response = bare.request(method, path, headers={"Host": "evil.example:8000"})
        assert response.status_code == 400, (path, response.text)
        body = response.json()
        assert body["error"] == "invalid_host"
        assert "127.0.0.1" in body["accepted"]
    with pytest.raises(WebSocketDenialResponse):
        bare.websocket_connect("/api/live", headers={"Host": "evil.example"}).__enter__()
    assert bare.app.state.runtime.controller.status().estopped is False  # type: ignore[attr-defined]


def test_allowed_hosts_follow_the_bind_address_and_the_public_url(tmp_path: Path) -> None:
    loopback = allowed_hosts(make_settings(tmp_path, allowed_hosts=()))
    assert set(loopback) == {"localhost", "127.0.0.1", "[::1]"}
    public = allowed_hosts(
        make_settings(tmp_path, allowed_hosts=(), public_url="https://lab.example.org:8443/")
    )
    assert "lab.example.org" in public
    lan = allowed_hosts(make_settings(tmp_path, allowed_hosts=(), host="0.0.0.0"))
    assert "localhost" in lan and "0.0.0.0" not in lan and len(lan) > 3


@pytest.mark.parametrize(
    "path",
    ["/api/device/faults/clear", "/api/device/estop", "/api/report", "/api/observers"],
)
def test_a_cross_origin_post_is_refused(bare: TestClient, path: str) -> None:
    # What a page on evil.example sends with fetch(..., {method: "POST", mode: "no-cors"}).
    response = bare.post(path, headers={"Origin": EVIL})
    assert response.status_code == 403, response.text
    assert response.json()["error"] == "cross_origin"
    assert "http://testserver" in response.json()["accepted"]
    assert bare.app.state.runtime.controller.status().estopped is False  # type: ignore[attr-defined]


def test_a_cross_origin_form_post_cannot_start_a_trial(bare: TestClient) -> None:
    sid = create_session(bare, headers={"Origin": "http://testserver"})["id"]
    # <form method=post action=http://127.0.0.1:8000/api/sessions/<sid>/trials/start>
    form = bare.post(
        f"/api/sessions/{sid}/trials/start",
        content=b"x=1",
        headers={"Origin": EVIL, "Content-Type": "application/x-www-form-urlencoded"},
    )
    assert form.status_code == 403
    # Even same-origin, a form body is not JSON: 415 naming the accepted type.
    same = bare.post(
        f"/api/sessions/{sid}/trials/start",
        content=b"x=1",
        headers={"Origin": "http://testserver", "Content-Type": "text/plain"},
    )
    assert same.status_code == 415
    assert same.json()["accepted"] == "Content-Type: application/json"
    assert bare.get(f"/api/sessions/{sid}").json()["phase"] == "idle"


def test_without_origin_only_a_client_with_an_authorization_header_may_change_state(
    bare: TestClient,
) -> None:
    refused = bare.post("/api/device/faults/clear")
    assert refused.status_code == 403
    assert "Authorization" in refused.json()["detail"]
    allowed = bare.post("/api/device/faults/clear", headers=experimenter_headers(bare))
    assert allowed.status_code == 200
    # Reads need no Origin: a GET cannot change state.
    assert bare.get("/api/device").status_code == 200


def test_the_live_websocket_refuses_a_foreign_origin(bare: TestClient) -> None:
    with pytest.raises(WebSocketDenialResponse) as denied:
        bare.websocket_connect("/api/live", headers={"Origin": EVIL}).__enter__()
    assert denied.value.status_code == 403
    with bare.websocket_connect("/api/live", headers={"Origin": "http://testserver"}) as ws:
        assert ws.receive_json()["type"] == "telemetry"


def test_pages_carry_the_security_headers_and_a_csp_without_unsafe_inline(
    client: TestClient,
) -> None:
    for path in ("/", "/participant", "/observe", "/api/health"):
        response = client.get(path)
        assert response.status_code == 200, path
        csp = response.headers["content-security-policy"]
        assert "frame-ancestors 'none'" in csp
        assert "unsafe-inline" not in csp and "unsafe-eval" not in csp
        assert "script-src 'self'" in csp
        assert response.headers["x-content-type-options"] == "nosniff"
        assert response.headers["referrer-policy"] == "no-referrer"


def test_a_body_over_the_limit_is_413_and_a_small_one_passes(tmp_path: Path) -> None:
    app = create_app(make_settings(tmp_path, max_body_bytes=2048))
    with TestClient(app, headers={"Origin": "http://testserver"}) as client:
        big = client.post("/api/pair", json={"code": "A" * 4000})
        assert big.status_code == 413
        assert "2048" in big.json()["accepted"]

        def chunks() -> object:  # no Content-Length: counted while streaming
            for _ in range(10):
                yield b" " * 1000

        streamed = client.post(
            "/api/pair", content=chunks(), headers={"Content-Type": "application/json"}
        )
        assert streamed.status_code == 413
        small = client.post("/api/pair", json={"code": "WRONG2"})
        assert small.status_code == 401


def test_a_nul_byte_or_an_overlong_report_path_is_404_not_500(client: TestClient) -> None:
    for path in ("/api/report/a%00b.html", "/api/report/" + "x" * 5000, "/api/report/%00"):
        response = client.get(path)
        assert response.status_code == 404, (path, response.text)
        assert response.json()["accepted"]


def test_every_error_says_what_is_accepted(auth_client: TestClient) -> None:
    secret = experimenter_headers(auth_client)
    responses = [
        auth_client.get("/api/sessions"),  # 401
        auth_client.get("/api/sessions/nope", headers=secret),  # 404
        auth_client.get("/api/nothing", headers=secret),  # 404 route
        auth_client.post("/api/sessions", json={"experiment": 1}, headers=secret),  # 422
        auth_client.post("/api/pair", json={"code": "WRONG2"}),  # 401 pairing
        auth_client.delete("/api/sessions", headers=secret),  # 405
    ]
    for response in responses:
        body = response.json()
        assert response.status_code >= 400
        assert isinstance(body["accepted"], str) and body["accepted"], (response.status_code, body)


def test_log_redaction_blanks_tokens_tickets_keys_and_bearer_headers() -> None:
    line = (
        '127.0.0.1:5 - "GET /api/live?ticket=abc123&x=1 HTTP/1.1" 101 '
        "/x?token=SECRETTOKEN #key=k3y Authorization: Bearer eyJhbGci.x-y"
    )
    cleaned = redact(line)
    for secret in ("abc123", "SECRETTOKEN", "k3y", "eyJhbGci"):
        assert secret not in cleaned
    assert "x=1" in cleaned and "ticket=[redacted]" in cleaned
