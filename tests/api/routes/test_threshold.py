"""A threshold session through the API: two-interval trials from the console's start button,
the participant's screen timed by interval but blind to the stimuli and to which interval held
the comparison, and the QUEST+ posterior on the console."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from tests.api.routes.test_participant import assert_blind
from tests.utils.factories import lab_client, pair_participant, wait_for_phase
from tests.utils.threshold_lab import THRESHOLD_QUICK, threshold_experiments

BUDGET = 3
PAUSE_S = 0.2
INTERVAL_S = 0.25  # each interval's (the design's trial_seconds, not the server's 0.3 s)


@pytest.fixture
def lab(tmp_path: Path) -> Iterator[TestClient]:
    experiments = threshold_experiments(
        tmp_path / "experiments", budget=BUDGET, trial_seconds=INTERVAL_S, pause_seconds=PAUSE_S
    )
    (tmp_path / "data").mkdir()
    with lab_client(tmp_path / "data", experiments_dir=experiments) as client:
        yield client


def assert_blind_to_the_order(body: object) -> None:
    text = json.dumps(body)
    for word in ("comparison", "reference", "difference", "T_smax", "params"):
        assert word not in text, f"{word!r} leaked into {text}"


def test_a_threshold_session_runs_two_interval_trials_and_the_tablet_stays_blind(
    lab: TestClient,
) -> None:
    listed = {e["name"]: e for e in lab.get("/api/experiments").json()}
    assert listed[THRESHOLD_QUICK]["valid"]
    created = lab.post("/api/sessions", json={"experiment": THRESHOLD_QUICK, "participant": "P03"})
    assert created.status_code == 201, created.text
    sid = created.json()["id"]
    participant = pair_participant(lab, sid)
    before = lab.get(f"/api/sessions/{sid}/adaptive/posterior").json()
    assert (before["answers"], before["budget"], before["history"]) == (0, BUDGET, [])
    assert lab.get(f"/api/sessions/{sid}/adaptive/posterior", headers=participant).status_code in (
        401, 403,
    )  # fmt: skip
    answers: list[float] = []
    rows_in_pauses = 0
    for n in range(BUDGET):
        started = lab.post(f"/api/sessions/{sid}/trials/start")
        assert started.status_code == 200, started.text
        trial = started.json()["current_trial"]
        during = lab.get("/api/participant/state", headers=participant).json()
        assert during["phase"] == "trial"
        assert during["two_interval"] == {
            "interval_seconds": INTERVAL_S, "pause_seconds": PAUSE_S,
            "question": "Which was stronger?", "first_value": 1.0, "second_value": 2.0,
        }  # fmt: skip
        assert 2 * INTERVAL_S < during["seconds_left"] <= 2 * INTERVAL_S + PAUSE_S
        assert_blind(during, trial["params"])
        assert_blind_to_the_order(during)
        wait_for_phase(lab, sid, "awaiting_rating")
        asking = lab.get("/api/participant/state", headers=participant).json()
        assert asking["phase"] == "rating" and asking["two_interval"] is not None
        assert_blind_to_the_order(asking)
        value = 1.0 if n % 2 == 0 else 2.0
        ack = lab.post(
            "/api/participant/ratings",
            json={"trial_id": asking["trial_id"], "value": value,
                  "idempotency_key": f"threshold-key-{n:04d}"},
            headers=participant,
        )  # fmt: skip
        assert ack.status_code == 200, ack.text
        assert_blind_to_the_order(ack.json())
        answers.append(value)
        # the trace covers interval, pause, interval.  This controller runs on the real clock, so
        # a host stall can swallow one pause's rows; every row that is there must be torque-free,
        # and the three pauses together must hold some (tests/control/test_two_interval.py checks
        # every tick of the pause in virtual time)
        trace = lab.app.state.runtime.service.load_telemetry(trial["id"])  # type: ignore[attr-defined]
        t = np.asarray(trace["t"], dtype=np.float64)
        assert t[-1] - t[0] >= 2 * INTERVAL_S + PAUSE_S - 0.01
        torque = np.asarray(trace["torque"], dtype=np.float64)
        pause = (t - t[0] > INTERVAL_S + 0.002) & (t - t[0] < INTERVAL_S + PAUSE_S - 0.002)
        assert np.all(torque[pause] == 0.0), torque[pause]
        rows_in_pauses += int(pause.sum())
    assert rows_in_pauses > 0
    done = lab.get(f"/api/sessions/{sid}").json()
    assert done["phase"] == "complete"
    info = lab.get(f"/api/sessions/{sid}/adaptive/posterior").json()
    assert info["answers"] == BUDGET
    assert [h["chosen"] for h in info["history"]] == [
        "first" if v == 1.0 else "second" for v in answers
    ]
    assert all(
        h["correct"] == ((h["chosen"] == "first") == h["comparison_first"]) for h in info["history"]
    )
    assert len(info["posterior"]) == len(info["slopes"])
    assert len(info["posterior"][0]) == len(info["thresholds"])
    assert sum(info["marginal"]) == pytest.approx(1.0)
    assert info["estimate"]["lower"] <= info["estimate"]["threshold"] <= info["estimate"]["upper"]


def test_the_posterior_of_a_grid_session_is_not_found(lab: TestClient) -> None:
    created = lab.post(
        "/api/sessions", json={"experiment": "crepitus_rating", "participant": "P04"}
    )
    sid = created.json()["id"]
    response = lab.get(f"/api/sessions/{sid}/adaptive/posterior")
    assert response.status_code == 404
    body: Any = response.json()
    assert "not a threshold design" in json.dumps(body)
    screen = lab.get("/api/participant/state", headers=pair_participant(lab, sid)).json()
    assert screen["two_interval"] is None
