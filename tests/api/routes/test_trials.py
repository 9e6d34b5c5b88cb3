"""Running trials end to end in process: start → countdown → rating → next; interrupt, void."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.api.routes.conftest import CONTROLLERS
from tests.utils.factories import create_session, pair_participant, wait_for_phase
from tests.utils.waiting import wait_for


@pytest.mark.parametrize("client", CONTROLLERS, indirect=True)
def test_the_countdown_ends_a_trial_and_the_rating_moves_on(client: TestClient) -> None:
    session = create_session(client)
    sid = session["id"]
    participant = pair_participant(client, sid)
    started = client.post(f"/api/sessions/{sid}/trials/start").json()
    assert started["phase"] == "running"
    assert 0 < started["seconds_left"] <= 0.3
    assert started["current_trial"]["params"]["T_smax"] > 0  # the experimenter sees them
    trial_id = started["current_trial"]["id"]
    assert client.get("/api/device").json()["in_trial"] is True

    waiting = wait_for_phase(client, sid, "awaiting_rating")
    assert waiting["current_trial"]["id"] == trial_id
    assert client.get("/api/device").json()["torque_enabled"] is False

    ack = client.post(
        "/api/participant/ratings",
        json={"trial_id": trial_id, "value": 2.45, "idempotency_key": "key-0001"},
        headers=participant,
    )
    assert ack.status_code == 200, ack.text
    assert ack.json() == {"trial_id": trial_id, "value": 2.45, "saved": True, "duplicate": False}
    after = client.get(f"/api/sessions/{sid}").json()
    assert after["phase"] == "idle"
    assert after["done_trials"] == 1
    assert after["current_trial"]["id"] != trial_id
    assert [t["rating"] for t in after["trials"] if t["id"] == trial_id] == [2.45]


def test_end_trial_early_then_second_start_is_refused_while_running(client: TestClient) -> None:
    sid = create_session(client)["id"]
    client.post(f"/api/sessions/{sid}/trials/start")
    again = client.post(f"/api/sessions/{sid}/trials/start")
    assert again.status_code == 409
    assert again.json()["error"] == "invalid_transition"
    ended = client.post(f"/api/sessions/{sid}/trials/end")
    assert ended.status_code == 200
    assert ended.json()["phase"] == "awaiting_rating"
    late = client.post(f"/api/sessions/{sid}/trials/end")
    assert late.status_code == 409


def test_interrupt_needs_a_reason_and_requeues_the_trial(client: TestClient) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    missing = client.post(f"/api/sessions/{sid}/trials/interrupt", json={})
    assert missing.status_code == 422
    assert "reason" in missing.json()["detail"]
    cut = client.post(f"/api/sessions/{sid}/trials/interrupt", json={"reason": "strap loose"})
    assert cut.status_code == 200, cut.text
    body = cut.json()
    assert body["phase"] == "idle"
    first = next(t for t in body["trials"] if t["id"] == trial_id)
    assert first["status"] == "interrupted"
    assert first["reason"] == "strap loose"
    assert client.get("/api/device").json()["in_trial"] is False


@pytest.mark.parametrize("blank", ["\x1f\x1f", " \x1c\t", "\u3000"])
def test_a_reason_or_note_of_separators_only_is_refused_by_the_schema_as_by_the_study(
    client: TestClient, blank: str
) -> None:
    """Python's ``str.strip`` (the study layer) also removes U+001C–U+001F, which the regex
    ``\\s`` does not count as space: the published pattern refuses them too, so a text the
    schema accepts is never refused later (schemathesis found "\\x1f\\x1f" answered 422)."""
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    kept = client.post(f"/api/sessions/{sid}/trials/interrupt", json={"reason": "\x1fstrap\x1f"})
    assert kept.status_code == 200, kept.text
    first = next(t for t in kept.json()["trials"] if t["id"] == trial_id)
    assert first["reason"] == "strap"  # stripped as the study layer strips
    for path, body in (  # the body is validated before the session's phase is looked at
        (f"/api/sessions/{sid}/trials/{trial_id}/notes", {"text": blank}),
        (f"/api/sessions/{sid}/trials/interrupt", {"reason": blank}),
    ):
        refused = client.post(path, json=body)
        assert refused.status_code == 422, refused.text
        assert refused.json()["detail"].startswith(f"body.{next(iter(body))}")  # names the field
    schemas = str(client.get("/openapi.json").json()["components"]["schemas"])
    assert "x1c-" in schemas  # the published pattern names the separators


def test_void_and_notes(client: TestClient) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    note = client.post(f"/api/sessions/{sid}/trials/{trial_id}/notes", json={"text": "hesitant"})
    assert note.status_code == 201
    assert note.json()["text"] == "hesitant"
    voided = client.post(f"/api/sessions/{sid}/trials/{trial_id}/void", json={"reason": "sneeze"})
    assert voided.status_code == 200, voided.text
    trial = next(t for t in voided.json()["trials"] if t["id"] == trial_id)
    assert trial["status"] == "voided"
    assert [n["text"] for n in trial["notes"]] == ["hesitant"]
    assert client.get("/api/device").json()["in_trial"] is False


@pytest.mark.parametrize("client", CONTROLLERS, indirect=True)
def test_estop_during_a_trial_cuts_it_and_blocks_the_next_until_cleared(
    client: TestClient,
) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    stopped = client.post("/api/device/estop")
    assert stopped.json()["estopped"] is True
    body = client.get(f"/api/sessions/{sid}").json()
    assert next(t for t in body["trials"] if t["id"] == trial_id)["status"] == "interrupted"
    refused = client.post(f"/api/sessions/{sid}/trials/start")
    assert refused.status_code == 409
    assert "e-stop" in refused.json()["detail"]
    unconfirmed = client.post("/api/device/estop/clear", json={"confirm": False})
    assert unconfirmed.status_code == 422
    cleared = client.post("/api/device/estop/clear", json={"confirm": True})
    assert cleared.json()["estopped"] is False
    assert client.post(f"/api/sessions/{sid}/trials/start").status_code == 200


@pytest.mark.parametrize("client", CONTROLLERS, indirect=True)
def test_trace_csv_of_an_ended_trial(client: TestClient) -> None:
    sid = create_session(client)["id"]
    trial_id = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    wait_for_phase(client, sid, "awaiting_rating")  # the 0.3 s countdown ran out
    url = f"/api/sessions/{sid}/trials/{trial_id}/trace.csv"
    # Telemetry is saved off the request path.
    assert wait_for(lambda: client.get(url).status_code == 200, timeout_s=10.0, poll_s=0.05)
    response = client.get(url)
    assert response.status_code == 200, response.text
    header = response.text.splitlines()[0]
    for column in ("t", "phi", "phi_dot", "torque", "phase"):
        assert column in header.split(",")
    assert len(response.text.splitlines()) > 100  # 0.3 s at 1 kHz, even on a loaded machine
    assert client.get(f"/api/sessions/{sid}/trials/nope/trace.csv").status_code == 404
