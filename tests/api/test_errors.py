"""Errors are JSON that say what was wrong and what is accepted; never HTML, never a 500."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient

from tests.utils.factories import lab_client


def test_unknown_session_is_a_json_404(client: TestClient) -> None:
    response = client.get("/api/sessions/does-not-exist")
    assert response.status_code == 404
    body = response.json()
    assert body["error"] == "not_found"
    assert "does-not-exist" in body["detail"]


def test_unknown_experiment_names_the_accepted_ones(client: TestClient) -> None:
    response = client.post("/api/sessions", json={"experiment": "nope", "participant": "P1"})
    assert response.status_code in (404, 422)
    assert "crepitus_rating" in response.json()["detail"]


def test_malformed_json_is_400_and_wrong_types_are_422_with_the_field(
    client: TestClient,
) -> None:
    broken = client.post(
        "/api/sessions", content=b"{not json", headers={"Content-Type": "application/json"}
    )
    assert broken.status_code == 400  # docs/api.md: 400 unparsable body
    assert broken.json()["error"] == "invalid_json"
    assert broken.json()["accepted"]
    wrong = client.post("/api/sessions", json={"experiment": 3, "participant": ""})
    assert wrong.status_code == 422
    detail = wrong.json()["detail"]
    assert "body.experiment" in detail and "body.participant" in detail
    assert wrong.json()["accepted"]
    extra = client.post(
        "/api/sessions", json={"experiment": "crepitus_rating", "participant": "P1", "x": 1}
    )
    assert extra.status_code == 422
    assert "body.x" in extra.json()["detail"]


def test_unknown_route_and_wrong_method_are_json(client: TestClient) -> None:
    missing = client.get("/api/nothing-here")
    assert missing.status_code == 404
    assert missing.json()["error"] == "http_error"
    wrong = client.delete("/api/sessions")
    assert wrong.status_code == 405
    assert "GET" in (wrong.json()["accepted"] or "")


def test_state_conflicts_are_409_naming_the_allowed_states(client: TestClient) -> None:
    sid = client.post(
        "/api/sessions", json={"experiment": "crepitus_rating", "participant": "P1"}
    ).json()["id"]
    response = client.post(f"/api/sessions/{sid}/trials/end")
    assert response.status_code == 409
    assert "running" in response.json()["detail"]


def test_built_pages_are_served(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    for name in ("index.html", "participant.html", "observer.html"):
        (dist / name).write_text(f"<!doctype html><title>{name}</title>", encoding="utf-8")
    (dist / "assets" / "app.js").write_text("console.log(1)", encoding="utf-8")
    with lab_client(tmp_path, frontend_dir=dist) as client:
        pages = (("/", "index"), ("/participant", "participant"), ("/observe", "observer"))
        for path, name in pages:
            response = client.get(path)
            assert response.status_code == 200
            assert response.headers["content-type"].startswith("text/html")
            assert f"{name}.html" in response.text
        assert client.get("/assets/app.js").text == "console.log(1)"


def test_missing_pages_explain_how_to_build_them(tmp_path: Path) -> None:
    with lab_client(tmp_path, frontend_dir=tmp_path / "nothing") as client:
        response = client.get("/participant")
        assert response.status_code == 503
        assert "npm run build" in response.json()["accepted"]
