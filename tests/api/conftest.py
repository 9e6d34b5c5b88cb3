"""Fixtures of the API tests: a started in-process app on the simulated device."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tests.utils.factories import lab_client


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    """Loopback, no login (the default), 0.3 s trials."""
    with lab_client(tmp_path) as c:
        yield c


@pytest.fixture
def auth_client(tmp_path: Path) -> Iterator[TestClient]:
    """Login required, as when bound to a lab network."""
    with lab_client(tmp_path, require_auth=True) as c:
        yield c
