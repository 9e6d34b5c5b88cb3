"""Paired tablets survive a restart, even a ``kill -9``; tokens are stored only hashed
(issue 9, item 9, the server half)."""

from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

from backend.store.public import DB_FILENAME
from tests.utils.factories import create_session, lab_client, pair_participant
from tests.utils.server import SECRET, LabServer


def test_a_token_works_after_a_restart_and_a_revoked_one_does_not(tmp_path: Path) -> None:
    with lab_client(tmp_path) as client:
        sid = create_session(client)["id"]
        kept, revoked = pair_participant(client, sid), pair_participant(client, sid)
        observer = client.post("/api/observers").json()["token"]
        client.get("/api/participant/state", headers=revoked)
        seen = [p for p in client.get(f"/api/sessions/{sid}/pairings").json() if p["last_seen_at"]]
        assert client.delete(f"/api/sessions/{sid}/pairings/{seen[0]['id']}").status_code == 204
    with lab_client(tmp_path) as client:  # a new app on the same data folder
        state = client.get("/api/participant/state", headers=kept)
        assert state.status_code == 200 and state.json()["session_id"] == sid
        assert client.get("/api/participant/state", headers=revoked).status_code == 401
        watcher = {"Authorization": f"Bearer {observer}"}
        assert client.get("/api/device", headers=watcher).status_code == 200
        assert client.get(f"/api/sessions/{sid}").json()["tablets_paired"] == 1
    database = sqlite3.connect(tmp_path / DB_FILENAME)
    try:
        stored = {row[0] for row in database.execute("SELECT token_hash FROM tokens")}
    finally:
        database.close()
    plain = kept["Authorization"].removeprefix("Bearer ")
    assert hashlib.sha256(plain.encode()).hexdigest() in stored
    assert plain.encode() not in (tmp_path / DB_FILENAME).read_bytes()


def test_a_tablet_stays_paired_across_a_kill_9_of_the_server(tmp_path: Path) -> None:
    with LabServer(tmp_path, 0.3) as server:
        status, session = server.request(
            "POST", "/api/sessions", {"experiment": "crepitus_rating", "participant": "P01"},
            SECRET,
        )  # fmt: skip
        assert status == 201
        status, code = server.request("POST", f"/api/sessions/{session['id']}/pairing", {}, SECRET)
        status, paired = server.request("POST", "/api/pair", {"code": code["code"]})
        assert status == 200
        assert server.process is not None
        server.process.kill()  # SIGKILL: no shutdown code runs
        server.process.wait(timeout=10)
    with LabServer(tmp_path, 0.3) as restarted:
        state = restarted.get("/api/participant/state", token=paired["token"])
        assert state["session_id"] == session["id"]
        status, _ = restarted.request("GET", "/api/participant/state", token="not-a-token")
        assert status == 401
