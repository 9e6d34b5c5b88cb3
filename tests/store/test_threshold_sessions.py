"""Threshold sessions in the store: two stimuli per trial (``trial_intervals``), the QUEST+
state persisted with each answer, and a restart at any step plans the same next trial."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from backend.study.adaptive import threshold
from backend.study.adaptive.lab_threshold import ThresholdDesign
from backend.study.states import SessionState, TrialStatus
from tests.store.helpers import StepClock
from tests.utils.threshold_lab import THRESHOLD_QUICK, chosen_by, threshold_experiments

BUDGET = 5


@pytest.fixture
def experiments(tmp_path: Path) -> Path:
    return threshold_experiments(tmp_path / "experiments", budget=BUDGET)


def open_service(tmp_path: Path, experiments: Path) -> SessionService:
    return SessionService(tmp_path / "data" / DB_FILENAME, experiments, clock=StepClock())


def answer_next(service: SessionService, session_id: str, key: str) -> tuple[float, float]:
    """Run the next trial and answer it by :func:`chosen_by`; returns (Δ, answer)."""
    trial = service.start_trial(session_id, "experimenter")
    service.end_trial(session_id, "experimenter")
    intervals = service.trial_intervals(session_id, trial.trial_id)
    assert intervals is not None
    value = chosen_by(intervals.first, intervals.second)
    service.submit_rating(session_id, trial.trial_id, value, key, "participant")
    return intervals.difference, value


def test_the_design_is_offered_with_two_intervals_and_the_answer_scale(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    assert THRESHOLD_QUICK in {e.name for e in service.list_experiments()}
    assert service.experiment_errors() == {}
    view = service.create_session(THRESHOLD_QUICK, "P01", "experimenter")
    design, row = service.threshold_state(view.session_id)
    assert isinstance(design, ThresholdDesign)
    assert (design.interval_seconds, design.pause_seconds) == (20.0, 1.0)
    assert view.trial_seconds == pytest.approx(41.0)  # interval, pause, interval
    assert (view.scale.minimum, view.scale.maximum, view.scale.step) == (1.0, 2.0, 1.0)
    assert row.kind == "threshold" and row.answers == 0
    assert len(view.trials) == 1 and view.planned_trials == BUDGET


def test_each_trial_stores_both_stimuli_and_the_order_the_pure_chooser_gives(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    sid = service.create_session(THRESHOLD_QUICK, "P01", "experimenter").session_id
    design, _ = service.threshold_state(sid)
    offline = threshold.start(design.threshold)
    for n in range(BUDGET):
        expected = threshold.next_trial(offline)
        pending = service.get_session(sid).current_trial
        assert pending is not None and pending.status is TrialStatus.PENDING
        stored = service.trial_intervals(sid, pending.trial_id)
        assert stored is not None
        assert (stored.first, stored.second) == (expected.first, expected.second)
        assert stored.comparison_first == expected.comparison_first
        assert stored.difference == expected.difference
        # the trial's own params are the comparison
        comparison = stored.first if stored.comparison_first else stored.second
        assert pending.params is not None
        assert pending.params.as_symbols() == pytest.approx(comparison)
        _, value = answer_next(service, sid, f"key-{n}")
        offline = threshold.update(offline, expected, "first" if value == 1.0 else "second")
        _, row = service.threshold_state(sid)
        assert row.state == offline.to_dict()  # persisted with the answer
    assert service.get_session(sid).state is SessionState.COMPLETED
    assert len(service.session_intervals(sid)) == BUDGET


def test_both_orders_occur_and_the_stimuli_are_never_changed(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    sid = service.create_session(THRESHOLD_QUICK, "P01", "experimenter").session_id
    for n in range(BUDGET):
        answer_next(service, sid, f"key-{n}")
    orders = {i.comparison_first for i in service.session_intervals(sid).values()}
    assert orders == {True, False}
    service.close()
    connection = sqlite3.connect(tmp_path / "data" / DB_FILENAME)
    with pytest.raises(sqlite3.IntegrityError, match="never changed"):
        connection.execute("UPDATE trial_intervals SET comparison_first = 1 - comparison_first")
    with pytest.raises(sqlite3.IntegrityError, match="never deleted"):
        connection.execute("DELETE FROM trial_intervals")


def test_a_cut_trial_is_presented_again_with_the_same_stimuli_in_the_same_order(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    sid = service.create_session(THRESHOLD_QUICK, "P01", "experimenter").session_id
    answer_next(service, sid, "key-0")
    cut = service.start_trial(sid, "experimenter")
    before = service.trial_intervals(sid, cut.trial_id)
    service.interrupt_trial(sid, "e-stop", "experimenter")
    again = service.get_session(sid).current_trial
    assert again is not None and again.trial_id != cut.trial_id
    after = service.trial_intervals(sid, again.trial_id)
    assert before is not None and after is not None
    assert (after.first, after.second, after.comparison_first) == (
        before.first, before.second, before.comparison_first,
    )  # fmt: skip
    _, row = service.threshold_state(sid)
    assert row.answers == 1  # the cut trial has no answer


def test_a_restart_between_the_commit_and_the_choice_plans_the_same_trial(
    tmp_path: Path, experiments: Path
) -> None:
    calm = open_service(tmp_path / "calm", experiments)
    sid = calm.create_session(THRESHOLD_QUICK, "P01", "experimenter", seed=7).session_id
    for n in range(3):
        answer_next(calm, sid, f"key-{n}")
    calm_next = calm.get_session(sid).current_trial
    assert calm_next is not None
    calm_intervals = calm.trial_intervals(sid, calm_next.trial_id)

    crashed = open_service(tmp_path / "crashed", experiments)
    sid2 = crashed.create_session(THRESHOLD_QUICK, "P01", "experimenter", seed=7).session_id
    for n in range(2):
        answer_next(crashed, sid2, f"key-{n}")
    # the third answer commits, but the process dies before the chooser runs
    trial = crashed.start_trial(sid2, "experimenter")
    crashed.end_trial(sid2, "experimenter")
    intervals = crashed.trial_intervals(sid2, trial.trial_id)
    assert intervals is not None
    crashed.plan_next = lambda session_id: None  # type: ignore[method-assign]
    crashed.submit_rating(
        sid2, trial.trial_id, chosen_by(intervals.first, intervals.second), "key-2", "participant"
    )
    assert crashed.get_session(sid2).current_trial is None  # nothing planned yet
    crashed.close()
    restarted = open_service(tmp_path / "crashed", experiments)  # plans at start-up
    planned = restarted.get_session(sid2).current_trial
    assert planned is not None
    got = restarted.trial_intervals(sid2, planned.trial_id)
    assert got is not None and calm_intervals is not None
    assert (got.first, got.second, got.comparison_first) == (
        calm_intervals.first, calm_intervals.second, calm_intervals.comparison_first,
    )  # fmt: skip
