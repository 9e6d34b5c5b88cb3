"""schemathesis against the OpenAPI schema, in process: no 5xx, responses match the schema.

The app's lifespan runs once (controller on the simulated device, a fresh store); schemathesis
then calls the ASGI app directly. Examples per operation are bounded to keep this under a minute.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings

from backend.api.app import create_app
from tests.utils.factories import make_settings

_tmp = Path(tempfile.mkdtemp(prefix="crepitus-fuzz-"))
_participant: dict[str, str] = {}
# schemathesis calls the app as http://testserver; the pages of that server send its Origin.
app = create_app(make_settings(_tmp, trial_seconds=0.2))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)
SAME_ORIGIN = {"Origin": "http://testserver"}
# POST /api/report runs `crepitus analyze` in a child process: seconds of imports and fitting,
# far more on a loaded machine. This test is about answers (no 5xx, the schema), not speed
# (benchmarks/web.py), so a call may take that long instead of schemathesis's 10 s default.
CALL_TIMEOUT_S = 120.0


@pytest.fixture(scope="module", autouse=True)
def running_app() -> Iterator[TestClient]:
    with TestClient(app, headers=SAME_ORIGIN) as client:
        # Give the fuzzer real ids to find: one session with a started and ended trial.
        sid = client.post(
            "/api/sessions", json={"experiment": "crepitus_rating", "participant": "FUZZ"}
        ).json()["id"]
        client.post(f"/api/sessions/{sid}/trials/start")
        client.post(f"/api/sessions/{sid}/trials/end")
        code = client.post(f"/api/sessions/{sid}/pairing").json()["code"]
        token = client.post("/api/pair", json={"code": code}).json()["token"]
        _participant["Authorization"] = f"Bearer {token}"
        yield client
    shutil.rmtree(_tmp, ignore_errors=True)


@schema.parametrize()
@settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
def test_api_never_fails_and_matches_its_schema(case: schemathesis.Case) -> None:
    case.call_and_validate(headers=dict(SAME_ORIGIN), timeout=CALL_TIMEOUT_S)


@schema.parametrize()
@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
def test_as_a_participant_too(case: schemathesis.Case) -> None:
    """The same with a paired participant's token: refusals are documented 403s, never 5xx."""
    response = case.call_and_validate(
        headers={**SAME_ORIGIN, **_participant}, timeout=CALL_TIMEOUT_S
    )
    assert "T_smax" not in response.text
