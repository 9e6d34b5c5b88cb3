"""The experimenter's trial view shows each trial's render model (a preset or composed model has
no paper parameters to show); the participant's view never does."""

from __future__ import annotations

import json
from typing import Any

from fastapi.testclient import TestClient

from backend.study.design import load_design
from tests.utils.factories import REPO, pair_participant


def test_the_experimenter_sees_each_trials_model_and_the_participant_does_not(
    client: TestClient,
) -> None:
    design = load_design(REPO / "experiments" / "spasticity_mas.toml")
    created = client.post(
        "/api/sessions", json={"experiment": "spasticity_mas", "participant": "C01"}
    )
    assert created.status_code == 201, created.text
    sid = created.json()["id"]
    participant = pair_participant(client, sid)
    started: dict[str, Any] = client.post(f"/api/sessions/{sid}/trials/start").json()
    trial = started["current_trial"]
    assert trial["params"] is None  # not the paper's crepitus alone
    session = client.get(f"/api/sessions/{sid}").json()
    model = trial["model"]
    assert model is not None and model["component"], model
    assert model in [m.as_dict() for m in design.models]  # one of the study's presets, whole
    assert model["name"].startswith("spasticity")
    state = client.get("/api/participant/state", headers=participant).json()
    text = json.dumps(state)
    assert '"model"' not in text and model["name"] not in text
    assert all(t["model"] is not None for t in session["trials"])
