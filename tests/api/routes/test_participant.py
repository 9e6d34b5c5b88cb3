"""The participant's view: scoped to its session, blind to parameters, refused elsewhere."""

from __future__ import annotations

import json

from fastapi.testclient import TestClient

from tests.utils.factories import create_session, pair_participant, wait_for_phase

PARAM_NAMES = ("T_k", "T_smax", "k_r", "params", "inertia", "stiffness", "kinetic", "static")


def assert_blind(body: object, params: dict[str, float]) -> None:
    text = json.dumps(body)
    for name in PARAM_NAMES:
        assert name not in text, f"{name!r} leaked into {text}"
    assert '"J"' not in text


def test_participant_state_follows_the_trial_and_never_reveals_parameters(
    client: TestClient,
) -> None:
    session = create_session(client)
    sid = session["id"]
    participant = pair_participant(client, sid)
    waiting = client.get("/api/participant/state", headers=participant)
    assert waiting.json()["phase"] == "waiting"
    started = client.post(f"/api/sessions/{sid}/trials/start").json()
    params = started["current_trial"]["params"]
    during = client.get("/api/participant/state", headers=participant).json()
    assert during["phase"] == "trial"
    assert 0 < during["seconds_left"] <= 0.3
    assert during["trial_number"] == 1
    assert_blind(during, params)
    wait_for_phase(client, sid, "awaiting_rating")
    rating = client.get("/api/participant/state", headers=participant).json()
    assert rating["phase"] == "rating"
    assert rating["trial_id"] == started["current_trial"]["id"]
    assert_blind(rating, params)
    ack = client.post(
        "/api/participant/ratings",
        json={"trial_id": rating["trial_id"], "value": 1.5, "idempotency_key": "k" * 16},
        headers=participant,
    )
    assert_blind(ack.json(), params)
    after = client.get("/api/participant/state", headers=participant).json()
    scale = after.pop("scale")  # the experiment file's scale (crepitus_rating.toml)
    assert (scale["min"], scale["max"], scale["step"], scale["decimals"]) == (1.0, 3.0, 0.05, 2)
    assert [a["value"] for a in scale["anchors"]] == [1.0, 2.0, 3.0]
    assert after == {
        "session_id": sid,
        "phase": "waiting",
        "trial_id": None,
        "trial_number": 2,
        "total_trials": 54,
        "seconds_left": None,
        "saved_rating": 1.5,
        "training": None,  # a rating experiment: no questions (training mode, issue 13)
        "two_interval": None,  # one stimulus per trial (threshold sessions: issue 14)
    }


def test_a_retried_rating_is_stored_once_and_a_changed_one_conflicts(client: TestClient) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    client.post(f"/api/sessions/{sid}/trials/end")
    body = {"trial_id": trial_id, "value": 2.0, "idempotency_key": "retry-key-1"}
    first = client.post("/api/participant/ratings", json=body, headers=participant)
    second = client.post("/api/participant/ratings", json=body, headers=participant)
    assert (first.status_code, second.status_code) == (200, 200)
    assert (first.json()["duplicate"], second.json()["duplicate"]) == (False, True)
    changed = client.post(
        "/api/participant/ratings", json={**body, "value": 2.5}, headers=participant
    )
    assert changed.status_code == 409
    assert changed.json()["error"] == "idempotency_conflict"
    trials = client.get(f"/api/sessions/{sid}").json()["trials"]
    assert [t["rating"] for t in trials if t["id"] == trial_id] == [2.0]


def test_off_grid_and_out_of_range_ratings_are_rejected_with_what_is_accepted(
    client: TestClient,
) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    client.post(f"/api/sessions/{sid}/trials/end")
    for value in (2.03, 0.5, 3.05):
        response = client.post(
            "/api/participant/ratings",
            json={"trial_id": trial_id, "value": value, "idempotency_key": f"key-{value:.2f}"},
            headers=participant,
        )
        assert response.status_code == 422, (value, response.text)
        assert "0.05" in response.json()["detail"]


def test_participant_is_refused_experimenter_endpoints(client: TestClient) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    for method, path in [
        ("GET", "/api/sessions"),
        ("GET", f"/api/sessions/{sid}"),
        ("POST", f"/api/sessions/{sid}/trials/start"),
        ("POST", "/api/device/estop"),
        ("GET", "/api/device"),
        ("GET", f"/api/sessions/{sid}/export.csv"),
        ("POST", f"/api/sessions/{sid}/pairing"),
        ("POST", "/api/observers"),
    ]:
        response = client.request(method, path, headers=participant)
        assert response.status_code == 403, (method, path, response.text)
        assert response.json()["error"] == "forbidden"
    assert client.get("/api/device").json()["estopped"] is False
    assert client.get(f"/api/sessions/{sid}").json()["phase"] == "idle"


def test_participant_cannot_rate_another_sessions_trial(client: TestClient) -> None:
    mine = create_session(client, "P01")["id"]
    other = create_session(client, "P02")["id"]
    participant = pair_participant(client, mine)
    trial_id = client.post(f"/api/sessions/{other}/trials/start").json()["current_trial"]["id"]
    client.post(f"/api/sessions/{other}/trials/end")
    response = client.post(
        "/api/participant/ratings",
        json={"trial_id": trial_id, "value": 2.0, "idempotency_key": "cross-session"},
        headers=participant,
    )
    assert response.status_code in (404, 409), response.text
    assert client.get(f"/api/sessions/{other}").json()["phase"] == "awaiting_rating"


def test_experimenter_without_a_participant_token_has_no_participant_state(
    client: TestClient,
) -> None:
    response = client.get("/api/participant/state")
    assert response.status_code == 403
