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
    assert times == sorted(times)
    gaps = [b - a for a, b in itertools.pairwise(times)]
    # Decimated to 200 Hz: no two samples closer than 3/4 of 5 ms of device time.
    assert min(gaps) >= 0.75 * 0.005 - 1e-6


def test_participant_and_unknown_tokens_are_refused(client: TestClient) -> None:
    sid = create_session(client)["id"]
    participant = pair_participant(client, sid)
    for headers, code in ((participant, 4403), ({"Authorization": "Bearer bogus"}, 4401)):
        with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect(
            "/api/live", headers=headers
        ) as ws:
            ws.receive_json()
        assert closed.value.code == code
