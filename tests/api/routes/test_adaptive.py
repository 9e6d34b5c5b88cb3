"""An adaptive session through the API: the same console and tablet routes run it, the
participant stays blind, and the experimenter sees the chooser and the surrogate's heat map."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.study.adaptive import optimize
from backend.study.adaptive.lab import DEFAULT_LIMITS
from backend.study.adaptive.schema import OptimizeSpec, load_adaptive
from backend.study.adaptive.space import ParameterSpace
from tests.api.routes.test_participant import assert_blind
from tests.utils.adaptive_lab import QUICK, adaptive_experiments, rating_of
from tests.utils.factories import lab_client, pair_participant, wait_for_phase

BUDGET = 6


@pytest.fixture
def experiments(tmp_path: Path) -> Path:
    return adaptive_experiments(tmp_path / "experiments", budget=BUDGET, initial_trials=3)


@pytest.fixture
def lab(tmp_path: Path, experiments: Path) -> Iterator[TestClient]:
    (tmp_path / "data").mkdir()
    with lab_client(tmp_path / "data", experiments_dir=experiments) as client:
        yield client


def run_one(client: TestClient, sid: str, participant: dict[str, str], n: int) -> dict[str, Any]:
    """Start, let the countdown end, rate as :func:`rating_of`; returns the trial's params."""
    started = client.post(f"/api/sessions/{sid}/trials/start")
    assert started.status_code == 200, started.text
    params: dict[str, Any] = started.json()["current_trial"]["params"]
    wait_for_phase(client, sid, "awaiting_rating")
    screen = client.get("/api/participant/state", headers=participant).json()
    assert_blind(screen, params)
    ack = client.post(
        "/api/participant/ratings",
        json={"trial_id": screen["trial_id"], "value": rating_of(params),
              "idempotency_key": f"adaptive-key-{n:04d}"},
        headers=participant,
    )  # fmt: skip
    assert ack.status_code == 200, ack.text
    assert_blind(ack.json(), params)
    return params


def test_an_adaptive_session_runs_from_the_console_and_the_tablet_to_its_budget(
    lab: TestClient, experiments: Path
) -> None:
    listing = lab.get("/api/experiments").json()
    names = [e["name"] for e in listing]
    assert names.index("crepitus_rating") < names.index(QUICK)  # the console preselects grid
    listed = {e["name"]: e for e in listing}
    assert listed[QUICK]["valid"] and listed[QUICK]["trial_count"] == BUDGET
    created = lab.post("/api/sessions", json={"experiment": QUICK, "participant": "P07"})
    assert created.status_code == 201, created.text
    sid = created.json()["id"]
    assert created.json()["total_trials"] == BUDGET
    participant = pair_participant(lab, sid)
    before = lab.get(f"/api/sessions/{sid}/adaptive").json()
    assert (before["answers"], before["budget"], before["recommendation"]) == (0, BUDGET, None)
    assert lab.get(f"/api/sessions/{sid}/adaptive/surface?x=T_smax&y=J").status_code == 409
    presented = [run_one(lab, sid, participant, n) for n in range(BUDGET)]
    done = lab.get(f"/api/sessions/{sid}").json()
    assert done["phase"] == "complete" and done["done_trials"] == BUDGET
    assert lab.get("/api/participant/state", headers=participant).json()["phase"] == "done"
    # the trials are the pure chooser's for this design and these ratings
    spec = load_adaptive(experiments / "adaptive" / f"{QUICK}.toml", DEFAULT_LIMITS)
    assert isinstance(spec, OptimizeSpec)
    state = optimize.start(spec)
    for params in presented:
        stimulus = {s: params[s] for s in spec.parameters}
        assert stimulus == optimize.next_trial(state, "P07")
        state = optimize.update(state, optimize.Answer(stimulus, rating_of(params), "P07"))
    info = lab.get(f"/api/sessions/{sid}/adaptive").json()
    assert info["answers"] == BUDGET
    assert info["recommendation"]["stimulus"] == optimize.recommend(state).stimulus
    assert [p["symbol"] for p in info["parameters"]] == ["T_k", "T_smax", "J"]


def test_the_surface_is_the_posterior_over_two_parameters_with_the_incumbent(
    lab: TestClient,
) -> None:
    sid = lab.post("/api/sessions", json={"experiment": QUICK, "participant": "P08"}).json()["id"]
    participant = pair_participant(lab, sid)
    for n in range(4):
        run_one(lab, sid, participant, n)
    response = lab.get(f"/api/sessions/{sid}/adaptive/surface?x=T_smax&y=J&points=9")
    assert response.status_code == 200, response.text
    body = response.json()
    assert len(body["x_values"]) == len(body["y_values"]) == 9
    assert np.array(body["mean"]).shape == np.array(body["sd"]).shape == (9, 9)
    assert body["x_values"][0] == 0.45 and body["x_values"][-1] == 1.0
    assert body["y_scale"] == "log"
    assert np.allclose(np.diff(np.log(body["y_values"])), np.log(0.04 / 0.002) / 8, rtol=1e-4)
    assert set(body["held"]) == {"T_k"}
    assert body["held"]["T_k"] == body["incumbent"]["stimulus"]["T_k"]
    assert len(body["presented"]) == 4
    assert all(np.array(body["sd"]).ravel() > 0)
    # the incumbent is the best posterior mean anywhere, so no grid cell beats it by much
    assert np.max(body["mean"]) <= body["incumbent"]["mean"] + 0.05
    # the map's mean at a grid cell is the surrogate's, recomputed here
    state = optimize.OptimizeState.from_dict(
        {"kind": "optimize", "design": body_design(lab, sid), "history": [
            {"stimulus": {"T_k": p["T_k"], "T_smax": p["T_smax"], "J": p["J"]},
             "rating": t["rating"], "participant": "P08"}
            for t in lab.get(f"/api/sessions/{sid}").json()["trials"] if t["rating"] is not None
            for p in [t["params"]]
        ]}
    )  # fmt: skip
    space = ParameterSpace.of(state.spec)
    point = {"T_k": body["held"]["T_k"], "T_smax": body["x_values"][3], "J": body["y_values"][5]}
    mean, _ = optimize.fit_surrogate(state).predict(space.to_unit(point)[None, :])
    assert mean[0] == pytest.approx(body["mean"][5][3], abs=1e-6)


def body_design(client: TestClient, sid: str) -> dict[str, Any]:
    lab_app = client.app
    service = lab_app.state.runtime.service  # type: ignore[attr-defined]
    design, _ = service.adaptive_state(sid)
    return design.adaptive.model_dump(mode="json")  # type: ignore[no-any-return]


def test_bad_axes_and_grid_sessions_are_refused_with_what_is_accepted(lab: TestClient) -> None:
    sid = lab.post("/api/sessions", json={"experiment": QUICK, "participant": "P09"}).json()["id"]
    run_one(lab, sid, pair_participant(lab, sid), 0)
    wrong = lab.get(f"/api/sessions/{sid}/adaptive/surface?x=k_r&y=J")
    assert wrong.status_code == 422
    assert "T_k, T_smax, J" in wrong.json()["accepted"]
    same = lab.get(f"/api/sessions/{sid}/adaptive/surface?x=J&y=J")
    assert same.status_code == 422 and "must differ" in same.json()["detail"]
    grid = lab.post("/api/sessions", json={"experiment": "crepitus_rating", "participant": "P10"})
    gid = grid.json()["id"]
    assert lab.get(f"/api/sessions/{gid}/adaptive").status_code == 404
    assert lab.get(f"/api/sessions/{gid}/adaptive/surface?x=T_k&y=J").status_code == 404
