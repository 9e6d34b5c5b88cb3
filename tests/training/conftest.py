"""Fixtures of the training-mode tests: a started in-process app on the simulated device."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tests.utils.factories import lab_client


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    """Loopback, no login, 0.3 s trials, the repository's experiments (case sets included)."""
    with lab_client(tmp_path) as c:
        yield c
