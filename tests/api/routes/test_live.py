"""The live WebSocket: batches of decimated samples; participants and strangers refused."""

from __future__ import annotations

import itertools
import time

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from tests.utils.factories import create_session, pair_participant


def test_live_batches_carry_velocity_torque_phase_and_wall_time(client: TestClient) -> None:
    with client.websocket_connect("/api/live") as ws:
        messages = [ws.receive_json() for _ in range(5)]
    for message in messages:
        assert message["type"] == "telemetry"
        n = len(message["t"])
        assert n >= 1
        for column in ("phi_dot", "torque", "phase", "wall_time"):
            assert len(message[column]) == n
        assert set(message["phase"]) <= {0, 1}
        assert abs(message["wall_time"][-1] - time.time()) < 5.0
    times = [t for m in messages for t in m["t"]]
    assert all(b > a for a, b in itertools.pairwise(times))
    # Decimated to 200 Hz on a grid (tests/control/test_live.py, in virtual time): whatever
    # this loaded machine's real clock does to the loop, each kept tick takes its own 5 ms
    # cell, up to a tick accepted 0.5 ms early, so n samples span more than (n - 2) cells.
    # (A tick kept late on the grid may lie closer than 5 ms to the next one.)
    period_s, early_s = 0.005, 0.0005
    assert len(times) >= 10
    assert len(times) - 1 < (times[-1] - times[0] + early_s) / period_s + 1


def test_participant_and_unknown_tokens_are_refused(client: TestClient) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    for headers, code in ((participant, 4403), ({"Authorization": "Bearer bogus"}, 4401)):
        with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect(
            "/api/live", headers=headers
        ) as ws:
            ws.receive_json()
        assert closed.value.code == code
