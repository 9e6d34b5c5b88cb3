"""A lab runtime that ends one trial and is then SIGKILLed, for the trace-durability test.

Usage: ``python -m tests.store.trace_kill_worker DB EXPERIMENTS``. Runs the real
:class:`~backend.api.runtime.LabRuntime` and :class:`SessionService` with a stand-in controller
whose ``end_trial`` returns a 60 s, 60 000-row recording with link quality. Prints
``ENDED <session_id> <trial_id>`` (flushed) the moment ``LabRuntime.end_trial`` returns, then
waits to be killed: whatever the runtime still does in the background never gets to run.
"""

from __future__ import annotations

import asyncio
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from backend.api.runtime import LabRuntime
from backend.settings import Settings
from backend.store.service import SessionService
from tests.store.helpers import make_columns

#: The link quality the stand-in controller reports (a degraded link).
QUALITY = {
    "ticks": 60_000,
    "new_sample_fraction": 0.685,
    "longest_gap_ms": 21.0,
    "bad_frames": 412,
    "crc_errors": 388,
    "saturated_ticks": 0,
    "degraded": 1,
}


@dataclass
class _Status:
    estopped: bool = False
    faults: tuple[str, ...] = ()


@dataclass
class _Recording:
    trial_key: str
    columns: dict[str, np.ndarray]
    quality: dict[str, float] = field(default_factory=lambda: dict(QUALITY))
    truncated: bool = False


class StandInController:
    """What the runtime uses of a controller; the recording is the trial's full trace."""

    def __init__(self) -> None:
        self.key: str | None = None

    def status(self) -> _Status:
        return _Status()

    def add_fault_listener(self, callback: Any) -> None:
        pass

    def start_trial(self, params: Any, trial_key: str) -> None:
        self.key = trial_key

    def end_trial(self) -> _Recording:
        assert self.key is not None
        return _Recording(self.key, make_columns(60_000))


async def run(db_path: Path, experiments: Path) -> None:
    service = SessionService(db_path, experiments)
    session = service.create_session("crepitus_rating", "P01", "experimenter", seed=5)
    settings = Settings(data_dir=db_path.parent, experiments_dir=experiments, trial_seconds=60)
    runtime = LabRuntime(settings, StandInController(), service)  # type: ignore[arg-type]
    await runtime.start()
    await runtime.start_trial(session.session_id)
    active = runtime.active
    assert active is not None
    await runtime.end_trial(session.session_id, "experimenter")
    print(f"ENDED {session.session_id} {active.trial_id}", flush=True)
    await asyncio.sleep(3600)  # the parent kills us here


if __name__ == "__main__":
    asyncio.run(run(Path(sys.argv[1]), Path(sys.argv[2])))
