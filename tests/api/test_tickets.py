"""The experimenter secret stays out of URLs: ``?token=`` is refused; single-use tickets for
one exact path open downloads and the live WebSocket (issue 9, item 2)."""

from __future__ import annotations

import datetime as dt

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.api.auth import AuthError, Principal, Role
from backend.api.tickets import TICKET_TTL_S, TicketBook, TicketRefused
from tests.utils.factories import create_session, experimenter_headers, pair_participant


def ticket(client: TestClient, path: str, headers: dict[str, str]) -> str:
    response = client.post("/api/tickets", json={"path": path}, headers=headers)
    assert response.status_code == 201, response.text
    body = response.json()
    assert body["path"] == path
    expires = dt.datetime.fromisoformat(body["expires_at"].replace("Z", "+00:00"))
    left = (expires - dt.datetime.now(dt.UTC)).total_seconds()
    assert 0 < left <= TICKET_TTL_S
    token: str = body["ticket"]
    return token


def test_the_secret_in_the_query_string_is_refused_everywhere(auth_client: TestClient) -> None:
    secret = auth_client.app.state.experimenter_secret  # type: ignore[attr-defined]
    sid = create_session(auth_client, headers=experimenter_headers(auth_client))["id"]
    for method, path in (
        ("GET", "/api/sessions"),
        ("GET", f"/api/sessions/{sid}/export.csv"),
        ("POST", "/api/device/estop"),
    ):
        response = auth_client.request(method, f"{path}?token={secret}")
        assert response.status_code == 401, (path, response.text)
        assert "POST /api/tickets" in response.json()["detail"]
    with pytest.raises(WebSocketDisconnect) as closed, auth_client.websocket_connect(
        f"/api/live?token={secret}"
    ) as ws:
        ws.receive_json()
    assert closed.value.code == 4401
    assert auth_client.get("/api/device", headers=experimenter_headers(auth_client)).json()[
        "estopped"
    ] is False


def test_a_ticket_opens_its_download_once(auth_client: TestClient) -> None:
    headers = experimenter_headers(auth_client)
    sid = create_session(auth_client, headers=headers)["id"]
    path = f"/api/sessions/{sid}/export.csv"
    once = ticket(auth_client, path, headers)
    first = auth_client.get(f"{path}?ticket={once}")
    assert first.status_code == 200, first.text
    assert first.headers["content-type"].startswith("text/csv")
    again = auth_client.get(f"{path}?ticket={once}")
    assert again.status_code == 401
    # Valid only for the exact path it names, and never on a non-download route.
    other = ticket(auth_client, path, headers)
    assert auth_client.get(f"/api/sessions/{sid}/audit?ticket={other}").status_code == 401
    wrong = ticket(auth_client, "/api/report/report.html", headers)
    assert auth_client.get(f"{path}?ticket={wrong}").status_code == 401


def test_tickets_are_refused_for_other_paths_and_roles(auth_client: TestClient) -> None:
    headers = experimenter_headers(auth_client)
    sid = create_session(auth_client, headers=headers)["id"]
    bad = auth_client.post("/api/tickets", json={"path": "/api/sessions"}, headers=headers)
    assert bad.status_code == 422
    participant = pair_participant(auth_client, sid, headers=headers)
    denied = auth_client.post(
        "/api/tickets", json={"path": f"/api/sessions/{sid}/export.csv"}, headers=participant
    )
    assert denied.status_code == 403
    assert auth_client.post("/api/tickets", json={"path": "/api/live"}).status_code == 401


def test_the_live_websocket_takes_a_ticket_and_an_observer_ticket_dies_with_its_token(
    auth_client: TestClient,
) -> None:
    headers = experimenter_headers(auth_client)
    with auth_client.websocket_connect(
        f"/api/live?ticket={ticket(auth_client, '/api/live', headers)}"
    ) as ws:
        assert ws.receive_json()["type"] == "telemetry"
    observer = auth_client.post("/api/observers", headers=headers).json()
    watcher = {"Authorization": f"Bearer {observer['token']}"}
    pending = ticket(auth_client, "/api/live", watcher)
    listed = auth_client.get("/api/observers", headers=headers).json()
    assert [o["id"] for o in listed] and observer["token"] not in str(listed)
    revoked = auth_client.delete(f"/api/observers/{listed[0]['id']}", headers=headers)
    assert revoked.status_code == 204
    with pytest.raises(WebSocketDisconnect) as closed, auth_client.websocket_connect(
        f"/api/live?ticket={pending}"
    ) as ws:
        ws.receive_json()
    assert closed.value.code == 4401


def test_ticket_book_expiry_and_single_use() -> None:
    book = TicketBook()
    experimenter = Principal(Role.EXPERIMENTER)
    issued = book.issue(experimenter, "/api/live", now=100.0)
    assert issued.expires_at == 100.0 + TICKET_TTL_S <= 160.0
    with pytest.raises(AuthError, match="expired"):
        book.redeem(issued.ticket, "/api/live", now=160.0)
    fresh = book.issue(experimenter, "/api/live", now=200.0)
    assert book.redeem(fresh.ticket, "/api/live", now=201.0) == experimenter
    with pytest.raises(AuthError):
        book.redeem(fresh.ticket, "/api/live", now=202.0)
    with pytest.raises(TicketRefused):
        book.issue(Principal(Role.OBSERVER), "/api/sessions/s1/export.csv")
