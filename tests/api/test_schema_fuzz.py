"""schemathesis against the OpenAPI schema, in process: no 5xx, responses match the schema.

The app's lifespan runs once for the module (controller on the simulated device, a fresh store):
schemathesis's pytest plugin ends an ASGI app's lifespan after every test, that is after every
operation, and starts it again for the next, so it is given :class:`OneLifespan` (the app, with
its lifespan kept running between operations). Between operations the device is put back as a
fresh start-up leaves it (e-stop released, faults cleared). Examples per operation are bounded to
keep this under a minute.
"""

from __future__ import annotations

import importlib
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import pytest
import requests
import schemathesis
from fastapi import FastAPI
from hypothesis import HealthCheck, settings
from schemathesis.python.asgi import get_client, shutdown_lifespans
from starlette.types import Receive, Scope, Send

from backend.api.app import CHOOSER, TRAINEES, create_app
from tests.utils.factories import make_settings

_tmp = Path(tempfile.mkdtemp(prefix="crepitus-fuzz-"))
_participant: dict[str, str] = {}
# schemathesis calls the app as http://testserver; the pages of that server send its Origin.


class OneLifespan:
    """``app`` as an ASGI app whose lifespan starts at the first ``lifespan.startup`` and ends
    only at a ``lifespan.shutdown`` after :meth:`finish`: the shutdowns between operations
    are answered without stopping the controller and the store. The lifespan runs in the task
    schemathesis starts it in, on its event loop, where the requests run too."""

    def __init__(self, app: FastAPI) -> None:
        self.app = app
        self.running: AbstractAsyncContextManager[Any] | None = None
        self.finishing = False

    def finish(self) -> None:
        """Let the next ``lifespan.shutdown`` end the app's lifespan."""
        self.finishing = True

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "lifespan":
            await self.app(scope, receive, send)
            return
        message = await receive()
        assert message["type"] == "lifespan.startup", message
        if self.running is None:
            self.running = self.app.router.lifespan_context(self.app)
            await self.running.__aenter__()
        await send({"type": "lifespan.startup.complete"})
        message = await receive()
        assert message["type"] == "lifespan.shutdown", message
        if self.finishing:
            running, self.running = self.running, None
            await running.__aexit__(None, None, None)
        await send({"type": "lifespan.shutdown.complete"})


# The app imports these (scipy, scikit-learn) on a worker thread at start-up. Imported here
# first, that import finds them loaded: it never compiles beside the fuzzer's thread (CPython
# 3.11 compiling on two threads at once raised "SystemError: AST constructor recursion depth
# mismatch" in that import here once).
for _heavy in (TRAINEES, CHOOSER):
    importlib.import_module(_heavy)
app = create_app(make_settings(_tmp, trial_seconds=0.2))
lab = OneLifespan(app)
schema = schemathesis.openapi.from_asgi("/openapi.json", lab)
SAME_ORIGIN = {"Origin": "http://testserver"}
# POST /api/report runs `crepitus analyze` in a child process: seconds of imports and fitting,
# far more on a loaded machine. This test is about answers (no 5xx, the schema), not speed
# (benchmarks/web.py), so a call may take that long instead of schemathesis's 10 s default.
CALL_TIMEOUT_S = 120.0


@pytest.fixture(scope="module", autouse=True)
def running_app() -> Iterator[requests.Session]:
    with get_client(lab) as client:  # starts the lifespan on schemathesis's event loop
        client.headers.update(SAME_ORIGIN)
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
        lab.finish()
        shutdown_lifespans()
    assert lab.running is None, "the app's lifespan did not end"
    shutil.rmtree(_tmp, ignore_errors=True)


@pytest.fixture(autouse=True)
def fresh_device(running_app: requests.Session) -> Iterator[None]:
    """After each operation, the device as a start-up leaves it: e-stop released, no fault."""
    yield
    with get_client(lab) as client:
        client.headers.update(SAME_ORIGIN)
        cleared = client.post("/api/device/estop/clear", json={"confirm": True})
        assert cleared.status_code == 200, cleared.text
        cleared = client.post("/api/device/faults/clear")
        assert cleared.status_code == 200, cleared.text
        status = cleared.json()
        assert not status["estopped"], status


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
