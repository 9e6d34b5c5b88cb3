"""A malformed participant code is a validation error (422) naming the field and the pattern."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.study.inputs import PARTICIPANT_PATTERN


@pytest.mark.parametrize("code", ["Jane Doe", "-lead", "P/01", "0.1.0", "名前"])
def test_an_invalid_participant_code_answers_422_with_the_pattern(
    client: TestClient, code: str
) -> None:
    response = client.post(
        "/api/sessions", json={"experiment": "crepitus_rating", "participant": code}
    )
    assert response.status_code == 422, response.text
    body = response.json()
    assert "participant" in body["detail"]
    assert "participant" in body["accepted"] and PARTICIPANT_PATTERN in body["accepted"]
    assert client.get("/api/sessions").json() == []  # nothing was created


def test_a_valid_code_still_creates_a_session(client: TestClient) -> None:
    response = client.post(
        "/api/sessions", json={"experiment": "crepitus_rating", "participant": "P_01-b"}
    )
    assert response.status_code == 201, response.text
