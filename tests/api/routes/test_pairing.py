"""Pairing over HTTP: codes with a QR, one use, rate limits; login when bound off loopback."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient

from tests.utils.factories import create_session, experimenter_headers, lab_client


def test_pairing_code_comes_with_a_link_and_an_svg_qr(client: TestClient) -> None:
    sid = create_session(client)["id"]
    pairing = client.post(f"/api/sessions/{sid}/pairing").json()
    assert pairing["url"].endswith(f"/participant#code={pairing['code']}")
    assert pairing["qr_svg"].lstrip().startswith("<svg")
    assert "<path" in pairing["qr_svg"]
    paired = client.post("/api/pair", json={"code": pairing["code"]})
    assert paired.status_code == 200
    assert paired.json()["session_id"] == sid
    reused = client.post("/api/pair", json={"code": pairing["code"]})
    assert reused.status_code == 401
    assert reused.json()["error"] == "pairing_rejected"


def test_pairing_an_unknown_session_is_404(client: TestClient) -> None:
    response = client.post("/api/sessions/nope/pairing")
    assert response.status_code == 404
    assert "nope" in response.json()["detail"]


def test_pairing_attempts_are_rate_limited(tmp_path: Path) -> None:
    with lab_client(tmp_path, pairing_attempts_per_minute=3) as client:
        sid = create_session(client)["id"]
        code = client.post(f"/api/sessions/{sid}/pairing").json()["code"]
        statuses = [client.post("/api/pair", json={"code": "WRONG2"}).status_code for _ in range(3)]
        assert statuses == [401, 401, 401]
        limited = client.post("/api/pair", json={"code": code})
        assert limited.status_code == 429
        assert int(limited.headers["Retry-After"]) >= 1
        assert "at most 3" in limited.json()["detail"]


def test_with_login_required_everything_but_health_and_pairing_needs_a_token(
    auth_client: TestClient,
) -> None:
    assert auth_client.get("/api/health").status_code == 200
    refused = auth_client.get("/api/sessions")
    assert refused.status_code == 401
    assert refused.headers["WWW-Authenticate"] == "Bearer"
    assert "login required" in refused.json()["detail"]
    wrong = auth_client.get("/api/sessions", headers={"Authorization": "Bearer not-the-secret"})
    assert wrong.status_code == 401
    headers = experimenter_headers(auth_client)
    assert auth_client.get("/api/sessions", headers=headers).status_code == 200
    sid = create_session(auth_client, headers=headers)["id"]
    code = auth_client.post(f"/api/sessions/{sid}/pairing", headers=headers).json()["code"]
    token = auth_client.post("/api/pair", json={"code": code}).json()["token"]
    who = auth_client.get("/api/whoami", headers={"Authorization": f"Bearer {token}"}).json()
    assert who == {"role": "participant", "session_id": sid, "auth_required": True}


def test_binding_beyond_loopback_forces_login(tmp_path: Path) -> None:
    from backend.settings import Settings

    assert Settings(data_dir=tmp_path, host="0.0.0.0", require_auth=False).auth_required
    assert not Settings(data_dir=tmp_path, host="127.0.0.1").auth_required
    assert Settings(data_dir=tmp_path, host="::1", require_auth=True).auth_required


def test_observer_token_is_read_only(client: TestClient) -> None:
    made = client.post("/api/observers").json()
    assert "/observe#token=" in made["url"]
    observer = {"Authorization": f"Bearer {made['token']}"}
    assert client.get("/api/device", headers=observer).status_code == 200
    assert client.post("/api/device/estop", headers=observer).status_code == 403
    assert client.get("/api/sessions", headers=observer).status_code == 403
    with client.websocket_connect("/api/live", headers=observer) as ws:
        assert ws.receive_json()["type"] == "telemetry"


def test_the_console_sees_how_many_tablets_are_paired(client: TestClient) -> None:
    sid = create_session(client)["id"]
    assert client.get(f"/api/sessions/{sid}").json()["tablets_paired"] == 0
    code = client.post(f"/api/sessions/{sid}/pairing").json()["code"]
    client.post("/api/pair", json={"code": code})
    assert client.get(f"/api/sessions/{sid}").json()["tablets_paired"] == 1
