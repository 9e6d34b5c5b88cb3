"""The route tests' client. A test that must behave the same with the controller in its own
process (``crepitus serve --controller process``) parametrizes it:
``@pytest.mark.parametrize("client", CONTROLLERS, indirect=True)``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.control import ProcessController
from tests.utils.factories import lab_client

#: The controller kinds a parametrized route test runs with.
CONTROLLERS = ("thread", "process")


@pytest.fixture
def client(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[TestClient]:
    """Loopback, no login, 0.3 s trials; the controller kind is the parameter (default thread)."""
    controller: str = getattr(request, "param", "thread")
    with lab_client(tmp_path, controller=controller) as c:
        runtime = c.app.state.runtime  # type: ignore[attr-defined]
        assert isinstance(runtime.controller, ProcessController) == (controller == "process")
        yield c
