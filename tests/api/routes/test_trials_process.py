"""The same trial runs with the controller in its own process (``crepitus serve --controller
process``): the API, faults, e-stop and telemetry behave exactly as with the thread."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.control import ProcessController
from tests.api.routes.test_trials import (
    test_estop_during_a_trial_cuts_it_and_blocks_the_next_until_cleared,
    test_the_countdown_ends_a_trial_and_the_rating_moves_on,
    test_trace_csv_of_an_ended_trial,
)
from tests.utils.factories import lab_client

__all__ = [
    "test_estop_during_a_trial_cuts_it_and_blocks_the_next_until_cleared",
    "test_the_countdown_ends_a_trial_and_the_rating_moves_on",
    "test_trace_csv_of_an_ended_trial",
]


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    with lab_client(tmp_path, controller="process") as c:
        assert isinstance(c.app.state.runtime.controller, ProcessController)  # type: ignore[attr-defined]
        yield c
