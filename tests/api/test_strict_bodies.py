"""Request bodies are not coerced: a boolean, a numeric string or a padded string is no
rating, and 1 is no confirmation (issue 9, item 5)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.utils.factories import create_session, pair_participant, wait_for_phase

BAD_RATINGS = (True, "2", "1e0", " 2.5 ", None, [2.0])


def test_a_rating_that_is_not_a_json_number_is_refused_naming_the_field(
    client: TestClient,
) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    trial = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    wait_for_phase(client, sid, "awaiting_rating")  # one real trial for all the cases
    for n, value in enumerate(BAD_RATINGS):
        response = client.post(
            "/api/participant/ratings",
            json={"trial_id": trial, "value": value, "idempotency_key": f"key-{n}-" + "x" * 10},
            headers=participant,
        )
        assert response.status_code == 422, (value, response.text)
        assert "body.value" in response.json()["detail"]
    session = client.get(f"/api/sessions/{sid}").json()
    assert session["done_trials"] == 0 and session["phase"] == "awaiting_rating"
    # An integer is a JSON number: 2 is a rating of 2.00.
    ok = client.post(
        "/api/participant/ratings",
        json={"trial_id": trial, "value": 2, "idempotency_key": "key-" + "y" * 12},
        headers=participant,
    )
    assert ok.status_code == 200, ok.text
    assert ok.json()["value"] == 2.0


@pytest.mark.parametrize("confirm", [1, "true", 1.0, "yes"])
def test_clearing_the_estop_needs_the_literal_true(client: TestClient, confirm: object) -> None:
    client.post("/api/device/estop")
    response = client.post("/api/device/estop/clear", json={"confirm": confirm})
    assert response.status_code == 422, response.text
    assert "body.confirm" in response.json()["detail"]
    assert client.get("/api/device").json()["estopped"] is True
    assert client.post("/api/device/estop/clear", json={"confirm": True}).status_code == 200
    assert client.get("/api/device").json()["estopped"] is False


def test_a_participant_code_that_is_a_number_is_refused(client: TestClient) -> None:
    body = {"experiment": "crepitus_rating", "participant": 7}
    response = client.post("/api/sessions", json=body)
    assert response.status_code == 422
    assert "body.participant" in response.json()["detail"]
