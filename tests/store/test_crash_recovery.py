"""Crash safety: a worker process is SIGKILLed at random points of a scripted session."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from backend.store.service import RECOVERY_REASON, SessionService
from backend.study.states import SessionState, TrialStatus
from tests.store.crash_worker import rating_for
from tests.store.helpers import EXPERIMENTS
from tests.utils.waiting import wait_for

REPO = Path(__file__).resolve().parents[2]


class Worker:
    """The crash worker process, its stdout lines (read by a thread) and its stderr file."""

    def __init__(self, db_path: Path, session_id: str, stderr_path: Path) -> None:
        self.stderr_path = stderr_path
        with open(stderr_path, "w") as stderr:
            self.process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "tests.store.crash_worker",
                    str(db_path),
                    str(EXPERIMENTS),
                    session_id,
                ],
                cwd=REPO,
                stdout=subprocess.PIPE,
                stderr=stderr,
                text=True,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.strip())

    def has(self, prefix: str) -> bool:
        return any(line.startswith(prefix) for line in self.lines)

    def wait_for(self, prefix: str, timeout_s: float) -> None:
        ended = lambda: self.has(prefix) or self.process.poll() is not None  # noqa: E731
        if not wait_for(ended, timeout_s, poll_s=0.01):
            raise AssertionError(f"worker did not print {prefix!r} in {timeout_s} s")
        if not self.has(prefix):
            self._reader.join(timeout=30)
            if self.has(prefix):
                return
            raise AssertionError(
                f"worker exited {self.process.returncode} before {prefix!r}: "
                f"{self.stderr_path.read_text()}"
            )

    def finish(self) -> list[str]:
        """Kill if still running, reap, drain stdout; returns every line printed."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(timeout=60)
        self._reader.join(timeout=30)
        assert self.process.stdout is not None
        self.process.stdout.close()
        return self.lines


def _check_position(db_path: Path, session_id: str) -> None:
    """After a restart: nothing is running and the current trial is the first unrated one."""
    service = SessionService(db_path, EXPERIMENTS)
    try:
        view = service.get_session(session_id)
        assert all(t.status is not TrialStatus.RUNNING for t in view.trials)
        assert view.state is not SessionState.RUNNING
        open_trials = [
            t for t in view.trials if t.status in (TrialStatus.PENDING, TrialStatus.AWAITING_RATING)
        ]
        if open_trials:
            assert view.current_trial == open_trials[0]
    finally:
        service.close()


@pytest.mark.slow
@pytest.mark.realtime  # kills a real process at random wall-clock instants
def test_sigkill_at_random_points_loses_and_duplicates_nothing(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    setup = SessionService(db_path, EXPERIMENTS)
    session = setup.create_session("crepitus_rating", "P01", "experimenter", seed=2026)
    planned = [(t.set_number, t.combination) for t in session.trials]
    setup.close()

    rng = random.Random(4242)
    acknowledged: dict[str, float] = {}
    kills = 0
    replays = 0
    for run in range(40):
        worker = Worker(db_path, session.session_id, tmp_path / f"stderr-{run}.txt")
        killed = False
        try:
            worker.wait_for("READY", timeout_s=60)
            if kills < 8:
                # a random number of further acknowledgements, then a random sub-step delay,
                # so kills land before, during and after commits
                acks = sum(line.startswith("ACK") for line in worker.lines)
                target = acks + rng.randint(0, 7)
                while (
                    sum(line.startswith("ACK") for line in worker.lines) < target
                    and worker.process.poll() is None
                ):
                    time.sleep(0.0005)
                time.sleep(rng.uniform(0.0, 0.01))
                if worker.process.poll() is None:
                    worker.process.send_signal(signal.SIGKILL)
                    killed = True
                    kills += 1
            else:
                worker.wait_for("DONE", timeout_s=120)
                worker.process.wait(timeout=60)  # let it exit by itself: finish() would kill it
        finally:
            lines = worker.finish()
        # a killed worker died of the SIGKILL; any other one must have exited cleanly
        expected_code = -signal.SIGKILL if killed else 0
        if worker.process.returncode != expected_code:
            raise AssertionError(
                f"worker exited {worker.process.returncode}, expected {expected_code}: "
                f"{worker.stderr_path.read_text()}"
            )
        replays += sum(line.startswith("REPLAY ") for line in lines)
        for line in lines:
            if line.startswith("ACK "):
                _, trial_id, value = line.split()
                assert acknowledged.get(trial_id, float(value)) == float(value)
                acknowledged[trial_id] = float(value)
        _check_position(db_path, session.session_id)
        if "DONE" in lines:
            break
    assert kills == 8
    assert replays >= 1

    final_service = SessionService(db_path, EXPERIMENTS)
    final = final_service.get_session(session.session_id)
    final_service.close()
    assert final.state is SessionState.COMPLETED
    rated = [t for t in final.trials if t.status is TrialStatus.RATED]
    # every acknowledged rating is stored with its value
    stored = {t.trial_id: t.rating for t in rated}
    for trial_id, value in acknowledged.items():
        assert stored[trial_id] == value
    # each (set, combination) rated exactly once: no loss, no duplicate
    assert sorted((t.set_number, t.combination) for t in rated) == sorted(planned)
    for trial in rated:
        assert trial.rating == rating_for(trial.trial_id)
    # same order as planned, apart from re-queued attempts of interrupted trials
    first_attempts = [(t.set_number, t.combination) for t in final.trials if t.repeat_of is None]
    assert first_attempts == planned
    for trial in final.trials:
        if trial.status is TrialStatus.INTERRUPTED:
            assert trial.reason == RECOVERY_REASON
            retry = [t for t in final.trials if t.repeat_of == trial.trial_id]
            assert len(retry) == 1
            assert retry[0].set_number == trial.set_number


def test_restart_marks_a_running_trial_interrupted_and_requeues_it(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    first = SessionService(db_path, EXPERIMENTS)
    view = first.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    tid = first.start_trial(view.session_id, "experimenter").trial_id
    first.close()  # as if the process died: no end_trial
    second = SessionService(db_path, EXPERIMENTS)
    after = second.get_session(view.session_id)
    assert after.state is SessionState.READY
    assert after.trials[0].status is TrialStatus.INTERRUPTED
    assert after.trials[0].reason == RECOVERY_REASON
    assert after.trials[27].repeat_of == tid
    assert after.current_trial == after.trials[1]
    entry = second.audit_log(view.session_id)[-1]
    assert (entry.action, entry.actor) == ("interrupt_trial", "system")
    second.close()
    third = SessionService(db_path, EXPERIMENTS)
    assert third.get_session(view.session_id) == after  # recovery is applied once
    third.close()


def test_awaiting_rating_survives_a_restart(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    first = SessionService(db_path, EXPERIMENTS)
    view = first.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    tid = first.start_trial(view.session_id, "experimenter").trial_id
    first.end_trial(view.session_id, "experimenter")
    first.close()
    second = SessionService(db_path, EXPERIMENTS)
    assert second.get_session(view.session_id).state is SessionState.AWAITING_RATING
    assert second.submit_rating(view.session_id, tid, 2.0, "k", "participant").value == 2.0
    second.close()


def test_reader_without_recovery_leaves_a_running_trial_alone(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    live = SessionService(db_path, EXPERIMENTS)
    view = live.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    live.start_trial(view.session_id, "experimenter")
    reader = SessionService(db_path, EXPERIMENTS, recover=False)
    assert reader.get_session(view.session_id).state is SessionState.RUNNING
    reader.close()
    assert live.end_trial(view.session_id, "experimenter").state is SessionState.AWAITING_RATING
    live.close()
