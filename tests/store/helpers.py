"""Helpers shared by the store tests and the export CLI test: a stepping clock, a trial driver
and a synthetic trace."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from backend.store.service import SessionService

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


class StepClock:
    """A deterministic clock: each call is 1 ms after the previous one."""

    def __init__(self) -> None:
        self.now = datetime(2026, 12, 12, 9, 0, tzinfo=UTC)

    def __call__(self) -> datetime:
        self.now += timedelta(milliseconds=1)
        return self.now


def run_to_rating(store: SessionService, session_id: str) -> str:
    """Start and end the next trial; returns its id (now awaiting a rating)."""
    trial = store.start_trial(session_id, "experimenter")
    store.end_trial(session_id, "experimenter")
    return trial.trial_id


def make_columns(rows: int = 60_000) -> dict[str, np.ndarray]:
    """A synthetic trace with every required column (1 ms apart)."""
    t = np.arange(rows) * 1e-3
    return {
        "t": t,
        "phi": np.sin(t),
        "phi_dot": np.cos(t),
        "theta": np.sin(t) * 0.9,
        "torque": 0.8 * np.sign(np.sin(5 * t)),
        "command": 0.1 * np.cos(t),
        "phase": (np.arange(rows) % 3 == 0).astype(np.int8),
        "flags": np.full(rows, 4, dtype=np.uint32),
    }
