"""Group-mode adaptive sessions through the API: ``/adaptive`` says the session is pooled, what
the surrogate holds, and both recommendations; ``/adaptive/surface`` gives this participant's
surface or the group's; the participant stays blind."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.study.adaptive import optimize
from tests.api.routes.test_participant import assert_blind
from tests.utils.adaptive_lab import adaptive_experiments, rating_of
from tests.utils.factories import lab_client, pair_participant, wait_for_phase

BUDGET = 5
GROUP = "adaptive_group"
ALONE = "adaptive_alone"
#: P02 rates everything this much higher than P01 (rating points): an offset to recover.
OFFSET = 0.3


@pytest.fixture
def lab(tmp_path: Path) -> Iterator[TestClient]:
    folder = tmp_path / "experiments"
    adaptive_experiments(folder, budget=BUDGET, initial_trials=2, name=GROUP, group=True)
    adaptive_experiments(folder, budget=BUDGET, initial_trials=2, name=ALONE)
    (tmp_path / "data").mkdir()
    with lab_client(tmp_path / "data", experiments_dir=folder) as client:
        yield client


def run_one(
    client: TestClient, sid: str, participant: dict[str, str], key: str, offset: float = 0.0
) -> None:
    started = client.post(f"/api/sessions/{sid}/trials/start")
    assert started.status_code == 200, started.text
    params: dict[str, Any] = started.json()["current_trial"]["params"]
    wait_for_phase(client, sid, "awaiting_rating")
    screen = client.get("/api/participant/state", headers=participant).json()
    assert_blind(screen, params)
    value = min(3.0, round(rating_of(params) + offset, 2))
    ack = client.post(
        "/api/participant/ratings",
        json={"trial_id": screen["trial_id"], "value": value,
              "idempotency_key": f"group-key-{key}"},
        headers=participant,
    )  # fmt: skip
    assert ack.status_code == 200, ack.text


def pooled_state(client: TestClient, sid: str) -> optimize.OptimizeState:
    service = client.app.state.runtime.service  # type: ignore[attr-defined]
    _, row = service.adaptive_state(sid)
    return optimize.OptimizeState.from_dict(row.state)


def recommendation(best: optimize.Recommendation) -> dict[str, Any]:
    return {"stimulus": best.stimulus, "mean": best.mean, "lower": best.lower,
            "upper": best.upper, "probability_best": best.probability_best}  # fmt: skip


def test_a_pooled_session_reports_its_pool_and_both_recommendations(lab: TestClient) -> None:
    first = lab.post("/api/sessions", json={"experiment": GROUP, "participant": "P01"}).json()
    second = lab.post("/api/sessions", json={"experiment": GROUP, "participant": "P02"}).json()
    one, two = pair_participant(lab, first["id"]), pair_participant(lab, second["id"])
    for n in range(3):  # interleaved, as two therapists taking turns on the dummy
        run_one(lab, first["id"], one, f"one-{n}")
        run_one(lab, second["id"], two, f"two-{n}", OFFSET)
    info = lab.get(f"/api/sessions/{second['id']}/adaptive").json()
    assert info["pooled"] is True
    assert info["answers"] == 3  # its own
    assert info["pool"] == {"answers": 6, "participants": 2, "sessions": 2}
    state = pooled_state(lab, second["id"])
    assert info["recommendation"] == recommendation(optimize.recommend(state, "P02"))
    assert info["group_recommendation"] == recommendation(optimize.recommend(state))
    # P02 rates higher than P01: its recommended mean is above the group's (the group's surface
    # lies between the two), P01's below it; the stimulus is the same (an offset is a shift)
    group_mean = info["group_recommendation"]["mean"]
    assert info["recommendation"]["mean"] > group_mean + OFFSET / 6
    p01 = lab.get(f"/api/sessions/{first['id']}/adaptive").json()
    assert p01["recommendation"]["mean"] < p01["group_recommendation"]["mean"] - OFFSET / 6

    query = f"/api/sessions/{second['id']}/adaptive/surface?x=T_smax&y=J&points=5"
    own = lab.get(query).json()
    group = lab.get(query + "&of=group").json()
    assert (own["of"], group["of"], own["pooled"], own["answers"]) == (
        "participant", "group", True, 6
    )  # fmt: skip
    # f + b_p against f: the posterior mean differs by the offset's posterior mean everywhere
    shift = np.array(own["mean"]) - np.array(group["mean"])
    assert np.ptp(shift) < 1e-6 and shift.mean() > OFFSET / 6
    assert not np.allclose(own["sd"], group["sd"])  # f + b_p is known where P02 rated, f less
    assert [p["own"] for p in own["presented"]] == [False, True] * 3
    assert lab.get(query + "&of=everyone").status_code == 422


def test_a_session_outside_group_mode_is_not_pooled(lab: TestClient) -> None:
    alone = lab.post("/api/sessions", json={"experiment": ALONE, "participant": "P03"}).json()
    other = lab.post("/api/sessions", json={"experiment": ALONE, "participant": "P04"}).json()
    token, other_token = pair_participant(lab, alone["id"]), pair_participant(lab, other["id"])
    run_one(lab, other["id"], other_token, "other-0")
    for n in range(2):
        run_one(lab, alone["id"], token, f"alone-{n}")
    info = lab.get(f"/api/sessions/{alone['id']}/adaptive").json()
    assert (info["pooled"], info["pool"], info["group_recommendation"]) == (False, None, None)
    assert info["answers"] == 2
    surface = lab.get(f"/api/sessions/{alone['id']}/adaptive/surface?x=T_smax&y=J&points=4")
    body = surface.json()
    assert body["answers"] == 2 and [p["own"] for p in body["presented"]] == [True, True]
    group = lab.get(f"/api/sessions/{alone['id']}/adaptive/surface?x=T_smax&y=J&points=4&of=group")
    assert np.allclose(group.json()["mean"], body["mean"])  # one participant: the same
