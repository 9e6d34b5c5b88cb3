from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, StepClock


@pytest.fixture
def db_path(tmp_path: Path) -> Path:
    return tmp_path / "data" / DB_FILENAME


@pytest.fixture
def service(db_path: Path) -> Iterator[SessionService]:
    store = SessionService(db_path, EXPERIMENTS, clock=StepClock())
    yield store
    store.close()
