from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from backend.store.public import DB_FILENAME
from backend.store.service import SessionService

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


class StepClock:
    """A deterministic clock: each call is 1 ms after the previous one."""

    def __init__(self) -> None:
        self.now = datetime(2026, 12, 12, 9, 0, tzinfo=UTC)

    def __call__(self) -> datetime:
        self.now += timedelta(milliseconds=1)
        return self.now


@pytest.fixture
def db_path(tmp_path: Path) -> Path:
    return tmp_path / "data" / DB_FILENAME


@pytest.fixture
def service(db_path: Path) -> Iterator[SessionService]:
    store = SessionService(db_path, EXPERIMENTS, clock=StepClock())
    yield store
    store.close()


def run_to_rating(store: SessionService, session_id: str) -> str:
    """Start and end the next trial; returns its id (now awaiting a rating)."""
    trial = store.start_trial(session_id, "experimenter")
    store.end_trial(session_id, "experimenter")
    return trial.trial_id
