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


def test_the_exports_and_the_analysis_carry_both_stimuli_and_the_answers(
    tmp_path: Path, experiments: Path
) -> None:
    import csv

    from analysis.adaptive import write_adaptive_report
    from backend.store.public import INTERVAL_COLUMNS, read_adaptive, read_intervals

    service = open_service(tmp_path, experiments)
    sid = service.create_session(THRESHOLD_QUICK, "P01", "experimenter").session_id
    answered = [answer_next(service, sid, f"key-{n}") for n in range(BUDGET)]
    stored = list(service.session_intervals(sid).values())
    path = service.export_session_intervals_csv(sid, tmp_path / "out")
    assert service.export_session_intervals_csv(
        service.create_session("crepitus_rating", "P02", "experimenter").session_id,
        tmp_path / "out",
    ) is None  # a grid session has no intervals CSV
    service.close()
    assert path is not None and path.name.endswith("_intervals.csv")
    with path.open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == INTERVAL_COLUMNS
    data = tmp_path / "data"
    public = read_intervals(data)
    assert len(rows) == len(public) == BUDGET
    together = zip(rows, public, stored, answered, strict=True)
    for row, cell, intervals, (difference, value) in together:
        assert float(row["first_T_smax"]) == intervals.first["T_smax"] == cell["first_T_smax"]
        assert float(row["second_T_smax"]) == intervals.second["T_smax"]
        assert row["comparison_first"] == str(intervals.comparison_first).lower()  # csv_cell
        assert float(row["difference"]) == difference
        assert row["answer"] == cell["answer"] == ("first" if value == 1.0 else "second")
        assert cell["correct"] == ((cell["answer"] == "first") == intervals.comparison_first)
    # crepitus analyze on the data folder: the psychometric fit and the trial history
    assert [r.kind for r in read_adaptive(data)] == ["threshold"]
    summary = write_adaptive_report([data], tmp_path / "report")
    fit = summary["adaptive"][THRESHOLD_QUICK]["participants"]["P01"]
    assert fit["trials"] == BUDGET
    assert [h["chosen"] for h in fit["history"]] == [c["answer"] for c in public]
    assert [h["correct"] for h in fit["history"]] == [c["correct"] for c in public]
    page = (tmp_path / "report" / "report.html").read_text(encoding="utf-8")
    assert "Trial history of P01" in page
    first = public[0]
    cells = [float(str(first[f"{which}_T_smax"])) for which in ("first", "second")]
    assert f"<td>{cells[0]:.4g}</td><td>{cells[1]:.4g}</td>" in page


def test_a_voided_answer_leaves_the_history_and_buys_one_more_trial(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    sid = service.create_session(THRESHOLD_QUICK, "P01", "experimenter").session_id
    answer_next(service, sid, "key-0")
    voided = service.get_session(sid).trials[0]
    answer_next(service, sid, "key-1")
    service.void_trial(sid, voided.trial_id, "the participant sneezed", "experimenter")
    _, row = service.threshold_state(sid)
    assert row.answers == 1  # only the second answer is left
    kept = service.trial_intervals(sid, service.get_session(sid).trials[1].trial_id)
    assert kept is not None
    assert row.state["history"][0]["difference"] == kept.difference
    for n in range(2, BUDGET + 1):  # BUDGET answers still count, one more trial than planned
        answer_next(service, sid, f"key-{n}")
    done = service.get_session(sid)
    assert done.state is SessionState.COMPLETED
    assert len(done.trials) == BUDGET + 1
