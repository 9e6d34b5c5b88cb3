"""Unpairing a tablet, revoking observers and a session's tokens, and weak secrets refused
(issue 9, item 7)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.api.auth import AuthError, secret_weakness
from tests.utils.cli import run_serve as run_cli
from tests.utils.factories import REPO, create_session, lab_client, pair_participant, wait_for_phase


def test_the_console_lists_paired_tablets_and_unpairing_one_stops_it_at_once(
    client: TestClient,
) -> None:
    sid = create_session(client)["id"]
    first, second = pair_participant(client, sid), pair_participant(client, sid)
    assert client.get("/api/participant/state", headers=first).status_code == 200
    listed = client.get(f"/api/sessions/{sid}/pairings").json()
    assert len(listed) == 2
    assert set(listed[0]) == {"id", "created_at", "expires_at", "last_seen_at"}
    for token in (first, second):
        assert token["Authorization"].removeprefix("Bearer ") not in str(listed)
    seen = [p for p in listed if p["last_seen_at"] is not None]
    assert len(seen) == 1  # the first tablet asked for its state
    gone = client.delete(f"/api/sessions/{sid}/pairings/{seen[0]['id']}")
    assert gone.status_code == 204
    assert client.get("/api/participant/state", headers=first).status_code == 401
    assert client.get("/api/participant/state", headers=second).status_code == 200
    assert [p["id"] for p in client.get(f"/api/sessions/{sid}/pairings").json()] == [
        p["id"] for p in listed if p["id"] != seen[0]["id"]
    ]
    assert client.get(f"/api/sessions/{sid}").json()["tablets_paired"] == 1
    again = client.delete(f"/api/sessions/{sid}/pairings/{seen[0]['id']}")
    assert again.status_code == 404
    other = create_session(client, "P02")["id"]
    remaining = client.get(f"/api/sessions/{sid}/pairings").json()[0]["id"]
    # A tablet is unpaired only through its own session.
    assert client.delete(f"/api/sessions/{other}/pairings/{remaining}").status_code == 404


def _one_trial_experiment(folder: Path) -> Path:
    text = (REPO / "experiments" / "crepitus_rating.toml").read_text(encoding="utf-8")
    text = text.replace("sets = 2", "sets = 1")
    text = text.replace("T_k = [0.1, 0.15, 0.25]", "T_k = [0.1]")
    text = text.replace("T_smax = [0.5, 0.65, 0.8]", "T_smax = [0.5]")
    text = text.replace("J = [0.0025, 0.01, 0.03]", "J = [0.01]")
    folder.mkdir()
    (folder / "crepitus_rating.toml").write_text(text, encoding="utf-8")
    return folder


def test_a_completed_sessions_tablets_are_revoked_after_the_done_screen(tmp_path: Path) -> None:
    experiments = _one_trial_experiment(tmp_path / "experiments")
    with lab_client(tmp_path, experiments_dir=experiments) as client:
        sid = create_session(client)["id"]
        assert client.get(f"/api/sessions/{sid}").json()["total_trials"] == 1
        tablet = pair_participant(client, sid)
        trial = client.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
        wait_for_phase(client, sid, "awaiting_rating")
        rated = client.post(
            "/api/participant/ratings",
            json={"trial_id": trial, "value": 2.0, "idempotency_key": "done-" + "k" * 10},
            headers=tablet,
        )
        assert rated.status_code == 200
        assert client.get(f"/api/sessions/{sid}").json()["phase"] == "complete"
        # The tablet still shows "done", but its token now ends within two minutes.
        assert client.get("/api/participant/state", headers=tablet).json()["phase"] == "done"
        tokens = client.app.state.tokens  # type: ignore[attr-defined]
        token = tablet["Authorization"].removeprefix("Bearer ")
        with pytest.raises(AuthError):
            tokens.resolve(token, now=time.time() + 121.0)


def test_weak_experimenter_secrets_are_refused_with_a_fresh_one_suggested() -> None:
    for weak in ("short-123", "aaaaaaaaaaaaaaaaaaaa", "passwordpassword", "0123456789abcdef"):
        assert secret_weakness(weak) is not None, weak
    assert secret_weakness("kX9fQ2-rT7zLpW4a") is None


def test_serve_refuses_a_weak_secret_in_one_line(tmp_path: Path) -> None:
    result = run_cli("--secret", "passwordpassword1", "--data", str(tmp_path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "easy to guess" in lines[0] and "freshly generated" in lines[0]
    suggested = lines[0].rsplit(" ", 1)[-1]
    assert secret_weakness(suggested) is None
