"""The analysis report on demand: refused during a trial, explains missing data, serves files."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.utils.factories import create_session, pair_participant


def test_without_rated_trials_the_report_says_why(client: TestClient) -> None:
    create_session(client)
    response = client.post("/api/report")
    assert response.status_code == 409
    assert response.json()["error"] == "report_failed"
    assert "no usable ratings" in response.json()["detail"]


def test_report_is_refused_while_a_trial_runs(client: TestClient) -> None:
    sid = create_session(client)["id"]
    client.post(f"/api/sessions/{sid}/trials/start")
    response = client.post("/api/report")
    assert response.status_code == 409
    assert "trial is running" in response.json()["detail"]


def test_report_files_are_experimenter_only_and_confined(client: TestClient) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    assert client.get("/api/report/report.html", headers=participant).status_code == 403
    assert client.get("/api/report/report.html").status_code == 404
    assert client.get("/api/report/..%2F..%2Fcrepitus.sqlite3").status_code == 404
