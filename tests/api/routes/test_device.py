"""The device panel: the link counters and the last trial's link quality (issue 9, item 11)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.api.routes.conftest import CONTROLLERS
from tests.utils.factories import create_session, wait_for_phase


@pytest.mark.parametrize("client", CONTROLLERS, indirect=True)
def test_the_panel_shows_the_link_and_the_last_trials_quality(client: TestClient) -> None:
    before = client.get("/api/device").json()
    assert before["last_trial_quality"] is None
    assert before["link_bad_frames"] == 0 and before["link_crc_errors"] == 0

    sid = create_session(client)["id"]
    client.post(f"/api/sessions/{sid}/trials/start")
    ended = wait_for_phase(client, sid, "awaiting_rating")

    panel = client.get("/api/device").json()
    quality = panel["last_trial_quality"]
    # The same numbers the store recorded with the trial, as the console shows them.
    assert quality == ended["current_trial"]["quality"]
    assert quality["ticks"] > 100  # a 0.3 s trial at 1 kHz
    assert quality["new_sample_fraction"] == 1.0  # the simulated device has no link to lose
    assert quality["degraded"] is False
    assert panel["link_bad_frames"] == 0
