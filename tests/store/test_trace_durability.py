"""No trace lost silently (issue 9, item 10): a server SIGKILLed right after a trial ended."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from backend.store.public import read_ratings
from backend.store.service import SessionService
from backend.store.traces import TraceStore, validate_columns
from backend.study.states import TrialStatus
from tests.store.helpers import EXPERIMENTS, make_columns, run_to_rating
from tests.store.trace_kill_worker import QUALITY

REPO = Path(__file__).resolve().parents[2]


def test_trace_is_stored_when_the_server_dies_right_after_the_trial_ends(
    tmp_path: Path,
) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    worker = subprocess.Popen(
        [sys.executable, "-m", "tests.store.trace_kill_worker", str(db_path), str(EXPERIMENTS)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert worker.stdout is not None
    line = worker.stdout.readline().split()
    worker.send_signal(signal.SIGKILL)  # right after LabRuntime.end_trial returned
    _, stderr = worker.communicate(timeout=60)
    assert line[:1] == ["ENDED"], stderr
    assert worker.returncode == -signal.SIGKILL
    session_id, trial_id = line[1], line[2]

    service = SessionService(db_path, EXPERIMENTS)
    try:
        trial = next(t for t in service.get_session(session_id).trials if t.trial_id == trial_id)
        assert trial.status is TrialStatus.AWAITING_RATING
        assert trial.has_telemetry and not trial.trace_missing
        assert len(service.load_telemetry(trial_id)["t"]) == 60_000
        assert trial.quality is not None
        assert trial.quality.new_sample_fraction == QUALITY["new_sample_fraction"]
        assert trial.quality.degraded
        ended = [e for e in service.audit_log(session_id) if e.action == "end_trial"]
        assert ended[0].after["trace"] == "stored"
    finally:
        service.close()


def test_a_trial_ended_without_its_trace_says_trace_missing_everywhere(
    service: SessionService,
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    trial_id = run_to_rating(service, view.session_id)  # no trace handed over
    trial = service.get_session(view.session_id).trials[0]
    assert (trial.trial_id, trial.trace_missing, trial.has_telemetry) == (trial_id, True, False)
    assert not service.get_session(view.session_id).trials[1].trace_missing  # never ran
    entry = next(e for e in service.audit_log(view.session_id) if e.action == "end_trial")
    assert entry.after["trace"] == "missing"
    assert "no trace was handed over" in (entry.detail or "")
    row = next(r for r in read_ratings(service.db_path) if r["trial_id"] == trial_id)
    assert row["trace_missing"] is True


def test_a_trace_the_disk_refuses_leaves_the_trial_ended_and_trace_missing(
    service: SessionService, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("backend.store.traces.write_trace", refuse)
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    service.start_trial(view.session_id, "experimenter")
    after = service.end_trial(view.session_id, "system", trace=make_columns(10))
    trial = after.trials[0]
    assert trial.status is TrialStatus.AWAITING_RATING  # the participant can still rate
    assert trial.trace_missing
    entry = service.audit_log(view.session_id)[-1]
    assert entry.after["trace"] == "missing"
    assert "No space left on device" in str(entry.after["trace_problem"])


def test_interrupt_and_void_store_the_trace_in_the_same_step(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    sid = view.session_id
    cut = service.start_trial(sid, "experimenter").trial_id
    service.interrupt_trial(sid, "e-stop", "system", trace=make_columns(30))
    voided = service.start_trial(sid, "experimenter").trial_id
    service.void_trial(sid, voided, "cuff slipped", "experimenter", trace=make_columns(40))
    assert len(service.load_telemetry(cut)["t"]) == 30
    np.testing.assert_array_equal(service.load_telemetry(voided)["t"], make_columns(40)["t"])
    trials = {t.trial_id: t for t in service.get_session(sid).trials}
    assert not trials[cut].trace_missing and not trials[voided].trace_missing


def test_a_trace_written_just_before_a_crash_is_kept_by_recovery(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    first = SessionService(db_path, EXPERIMENTS)
    session_id = first.create_session("crepitus_rating", "P01", "experimenter", seed=1).session_id
    trial_id = first.start_trial(session_id, "experimenter").trial_id
    # what end_trial does before its commit: the trace file is on disk, fsynced ...
    TraceStore(tmp_path).save(session_id, trial_id, validate_columns(trial_id, make_columns(25)))
    first.close()  # ... and then the process dies
    second = SessionService(db_path, EXPERIMENTS)
    try:
        trial = second.get_session(session_id).trials[0]
        assert trial.status is TrialStatus.INTERRUPTED
        assert trial.has_telemetry and not trial.trace_missing
        assert len(second.load_telemetry(trial_id)["t"]) == 25
        assert second.audit_log(session_id)[-1].after["trace"] == "stored"
    finally:
        second.close()


def test_recovery_without_a_trace_file_says_why_it_is_missing(tmp_path: Path) -> None:
    db_path = tmp_path / "crepitus.sqlite3"
    first = SessionService(db_path, EXPERIMENTS)
    session_id = first.create_session("crepitus_rating", "P01", "experimenter", seed=1).session_id
    first.start_trial(session_id, "experimenter")
    first.close()
    second = SessionService(db_path, EXPERIMENTS)
    try:
        assert second.get_session(session_id).trials[0].trace_missing
        after = second.audit_log(session_id)[-1].after
        assert (after["trace"], after["trace_problem"]) == (
            "missing",
            "the server stopped before the trace was saved",
        )
    finally:
        second.close()
