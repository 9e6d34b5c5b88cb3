"""Session lifecycle and transitions of SessionService."""

from pathlib import Path

import pytest

from backend.store.service import SessionService
from backend.study.errors import InvalidInput, InvalidTransition, NotFound
from backend.study.states import SessionState, TrialStatus
from tests.store.helpers import EXPERIMENTS, StepClock, run_to_rating


def test_list_experiments_summarises_the_paper_design(service: SessionService) -> None:
    summaries = {s.name: s for s in service.list_experiments()}
    paper = summaries["crepitus_rating"]
    assert paper.combination_count == 27
    assert paper.planned_trials == 54
    assert paper.fixed == {"k_r": 100.0}
    assert paper.scale.step == 0.05
    assert service.experiment_errors() == {}


def test_new_session_exposes_everything_a_ui_needs(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=42)
    assert view.state is SessionState.CREATED
    assert (view.participant, view.experiment, view.experiment_version) == (
        "P01",
        "crepitus_rating",
        "1.0",
    )
    assert view.seed == 42
    assert view.trial_seconds == 60.0
    assert (view.scale.minimum, view.scale.maximum, view.scale.step) == (1.0, 3.0, 0.05)
    assert [a.value for a in view.scale.anchors] == [1.0, 2.0, 3.0]
    assert len(view.trials) == 54
    assert (view.rated_count, view.remaining_count, view.planned_trials) == (0, 54, 54)
    assert view.current_trial is not None
    assert view.current_trial.overall_index == 1
    assert view.current_trial.status is TrialStatus.PENDING
    assert service.get_session(view.session_id) == view
    assert [s.session_id for s in service.list_sessions()] == [view.session_id]


def test_stored_order_is_the_seeded_trial_list(service: SessionService) -> None:
    from backend.study.design import load_design
    from backend.study.trials import build_trial_list

    view = service.create_session("crepitus_rating", "P02", "experimenter", seed=7)
    planned = build_trial_list(load_design(EXPERIMENTS / "crepitus_rating.toml"), 7)
    assert [(t.set_number, t.index_in_set, t.params) for t in view.trials] == [
        (p.set_number, p.index_in_set, p.params) for p in planned
    ]


def test_seed_is_drawn_per_session(service: SessionService) -> None:
    seeds = {
        service.create_session("crepitus_rating", f"P{i}", "experimenter").seed for i in range(5)
    }
    assert len(seeds) == 5


def test_full_session_runs_to_completion(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P03", "experimenter", seed=3)
    for number in range(1, 55):
        trial = service.start_trial(view.session_id, "experimenter")
        assert trial.overall_index == number
        assert trial.status is TrialStatus.RUNNING
        assert service.get_session(view.session_id).state is SessionState.RUNNING
        awaiting = service.end_trial(view.session_id, "experimenter")
        assert awaiting.state is SessionState.AWAITING_RATING
        assert awaiting.current_trial is not None
        assert awaiting.current_trial.trial_id == trial.trial_id
        receipt = service.submit_rating(
            view.session_id, trial.trial_id, 1.0 + (number % 41) * 0.05, f"k{number}", "participant"
        )
        assert receipt.value == round(1.0 + (number % 41) * 0.05, 2)
    final = service.get_session(view.session_id)
    assert final.state is SessionState.COMPLETED
    assert final.current_trial is None
    assert (final.rated_count, final.remaining_count) == (54, 0)
    with pytest.raises(InvalidTransition, match="completed: start_trial is not allowed"):
        service.start_trial(view.session_id, "experimenter")


@pytest.mark.parametrize("code", ["", "Jane Doe", "a" * 33, "-lead", "P/01", "名前"])
def test_participant_must_be_a_pseudonymous_code(service: SessionService, code: str) -> None:
    with pytest.raises(InvalidInput, match="participant: must be a pseudonymous code"):
        service.create_session("crepitus_rating", code, "experimenter")


def test_unknown_experiment_session_and_trial(service: SessionService) -> None:
    available = "available: adaptive_best, adaptive_best_group, crepitus_rating, crepitus_wide"
    with pytest.raises(NotFound, match=available):
        service.create_session("nope", "P01", "experimenter")
    with pytest.raises(NotFound, match="no session 'sX'"):
        service.get_session("sX")
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    with pytest.raises(NotFound, match="has no trial 'tX'"):
        service.void_trial(view.session_id, "tX", "why", "experimenter")


@pytest.mark.parametrize(
    ("call", "state_words"),
    [
        (lambda s, sid: s.end_trial(sid, "experimenter"), "created: end_trial"),
        (lambda s, sid: s.interrupt_trial(sid, "x", "system"), "created: interrupt_trial"),
        (lambda s, sid: s.resume(sid, "experimenter"), "created: resume"),
    ],
)
def test_invalid_transitions_from_created_change_nothing(
    service: SessionService, call: object, state_words: str
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    before = service.audit_log(view.session_id)
    with pytest.raises(InvalidTransition, match=state_words):
        call(service, view.session_id)  # type: ignore[operator]
    assert service.get_session(view.session_id) == view
    assert service.audit_log(view.session_id) == before


def test_running_trial_cannot_be_started_twice_or_paused(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    service.start_trial(view.session_id, "experimenter")
    with pytest.raises(InvalidTransition, match="running: start_trial"):
        service.start_trial(view.session_id, "experimenter")
    with pytest.raises(InvalidTransition, match="running: pause"):
        service.pause(view.session_id, "experimenter")


def test_pause_and_resume_return_to_the_previous_state(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    trial_id = run_to_rating(service, view.session_id)
    paused = service.pause(view.session_id, "experimenter", reason="participant break")
    assert paused.state is SessionState.PAUSED
    assert paused.paused_from is SessionState.AWAITING_RATING
    with pytest.raises(InvalidTransition, match="paused: submit_rating"):
        service.submit_rating(view.session_id, trial_id, 2.0, "k", "participant")
    with pytest.raises(InvalidTransition, match="paused: start_trial"):
        service.start_trial(view.session_id, "experimenter")
    resumed = service.resume(view.session_id, "experimenter")
    assert resumed.state is SessionState.AWAITING_RATING
    assert resumed.paused_from is None
    service.submit_rating(view.session_id, trial_id, 2.0, "k", "participant")


def test_interrupt_appends_to_end_of_set_by_default(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=11)
    trial = service.start_trial(view.session_id, "experimenter")
    after = service.interrupt_trial(view.session_id, "e-stop pressed", "system")
    assert after.state is SessionState.READY
    cut = next(t for t in after.trials if t.trial_id == trial.trial_id)
    assert cut.status is TrialStatus.INTERRUPTED
    assert cut.reason == "e-stop pressed"
    assert cut.ended_at is not None
    retry = next(t for t in after.trials if t.repeat_of == trial.trial_id)
    assert retry.status is TrialStatus.PENDING
    assert (retry.set_number, retry.index_in_set, retry.overall_index) == (1, 28, 28)
    assert retry.params == trial.params
    assert after.trials[28].set_number == 2
    assert after.current_trial is not None
    assert after.current_trial.overall_index == 2
    assert after.remaining_count == 54
    log = service.audit_log(view.session_id)[-1]
    assert (log.action, log.actor, log.detail) == ("interrupt_trial", "system", "e-stop pressed")
    assert log.after["policy"] == "append"


def test_interrupt_repeats_at_once_when_configured(service: SessionService) -> None:
    view = service.create_session("crepitus_wide", "P01", "experimenter", seed=11)
    service.start_trial(view.session_id, "experimenter")
    service.end_trial(view.session_id, "experimenter")
    first = view.trials[0]
    service.submit_rating(view.session_id, first.trial_id, 2.0, "k1", "participant")
    second = service.start_trial(view.session_id, "experimenter")
    after = service.interrupt_trial(view.session_id, "fault: encoder", "system")
    assert after.current_trial is not None
    assert after.current_trial.repeat_of == second.trial_id
    assert after.current_trial.overall_index == 3
    assert after.current_trial.params == second.params
    assert after.trials[3].trial_id == view.trials[2].trial_id


def test_interrupt_needs_a_reason(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    service.start_trial(view.session_id, "experimenter")
    with pytest.raises(InvalidInput, match="reason must be a non-empty text"):
        service.interrupt_trial(view.session_id, "  ", "experimenter")


def test_void_running_awaiting_pending_and_rated(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=5)
    sid = view.session_id
    service.start_trial(sid, "experimenter")
    voided = service.void_trial(sid, view.trials[0].trial_id, "cuff slipped", "experimenter")
    assert voided.state is SessionState.READY
    assert voided.trials[0].status is TrialStatus.VOIDED
    assert voided.trials[0].reason == "cuff slipped"
    assert voided.current_trial is not None
    assert voided.current_trial.trial_id == view.trials[1].trial_id
    run_to_rating(service, sid)
    assert service.void_trial(sid, view.trials[1].trial_id, "x", "experimenter").state is (
        SessionState.READY
    )
    skipped = service.void_trial(sid, view.trials[2].trial_id, "skip", "experimenter")
    assert skipped.current_trial is not None
    assert skipped.current_trial.trial_id == view.trials[3].trial_id
    tid = run_to_rating(service, sid)
    service.submit_rating(sid, tid, 2.5, "k", "participant")
    rated_void = service.void_trial(sid, tid, "participant misheard", "experimenter")
    trial = next(t for t in rated_void.trials if t.trial_id == tid)
    assert (trial.status, trial.rating) == (TrialStatus.VOIDED, 2.5)
    with pytest.raises(InvalidTransition, match="voided; only"):
        service.void_trial(sid, tid, "again", "experimenter")


def test_repeat_voided_trial_runs_it_next_once(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=5)
    sid = view.session_id
    tid = run_to_rating(service, sid)
    service.void_trial(sid, tid, "noise", "experimenter")
    repeated = service.repeat_trial(sid, tid, "redo", "experimenter")
    assert repeated.current_trial is not None
    assert repeated.current_trial.repeat_of == tid
    again = service.start_trial(sid, "experimenter")
    assert again.params == view.trials[0].params
    service.end_trial(sid, "experimenter")
    service.submit_rating(sid, again.trial_id, 2.0, "k", "participant")
    with pytest.raises(InvalidTransition, match="already repeated"):
        service.repeat_trial(sid, tid, "redo", "experimenter")
    with pytest.raises(InvalidTransition, match="rated; only interrupted or voided"):
        service.repeat_trial(sid, again.trial_id, "redo", "experimenter")


def test_repeat_moves_an_appended_attempt_forward(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=5)
    sid = view.session_id
    trial = service.start_trial(sid, "experimenter")
    service.interrupt_trial(sid, "fault", "system")
    moved = service.repeat_trial(sid, trial.trial_id, "do it now", "experimenter")
    attempts = [t for t in moved.trials if t.repeat_of == trial.trial_id]
    assert len(attempts) == 1
    assert moved.current_trial == attempts[0]
    assert len(moved.trials) == 55


def test_voiding_the_last_pending_trial_completes(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    for trial in view.trials[:-1]:
        service.void_trial(view.session_id, trial.trial_id, "skip", "experimenter")
    done = service.void_trial(view.session_id, view.trials[-1].trial_id, "skip", "experimenter")
    assert done.state is SessionState.COMPLETED
    with pytest.raises(InvalidTransition, match="completed: repeat_trial"):
        service.repeat_trial(view.session_id, view.trials[0].trial_id, "r", "experimenter")


def test_notes_attach_to_trials_and_session(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    note = service.add_note(
        view.session_id, view.trials[0].trial_id, "felt grinding", "experimenter"
    )
    service.add_note(view.session_id, None, "room 21 °C", "experimenter")
    after = service.get_session(view.session_id)
    assert after.trials[0].notes == (note,)
    assert [n.text for n in after.notes] == ["room 21 °C"]
    with pytest.raises(InvalidInput, match="note must be a non-empty text"):
        service.add_note(view.session_id, None, "", "experimenter")


def test_audit_records_every_change_with_before_and_after(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter", seed=1)
    tid = run_to_rating(service, view.session_id)
    service.submit_rating(view.session_id, tid, 2.0, "k", "participant")
    log = service.audit_log(view.session_id)
    assert [(e.action, e.actor) for e in log] == [
        ("create_session", "experimenter"),
        ("start_trial", "experimenter"),
        ("end_trial", "experimenter"),
        ("submit_rating", "participant"),
    ]
    assert log[1].before == {"state": "created", "trial_status": "pending"}
    assert log[1].after == {"state": "running", "trial_status": "running"}
    assert log[3].after["rating"] == 2.0
    assert all(e.at.endswith("Z") for e in log)
    assert [e.entry_id for e in log] == sorted(e.entry_id for e in log)


def test_unknown_actor_is_refused(service: SessionService) -> None:
    with pytest.raises(InvalidTransition, match="unknown actor role 'root'"):
        service.create_session("crepitus_rating", "P01", "root")


def test_session_uses_its_stored_design_after_the_file_changes(tmp_path: Path) -> None:
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    source = (EXPERIMENTS / "crepitus_rating.toml").read_text()
    (experiments / "crepitus_rating.toml").write_text(source)
    store = SessionService(tmp_path / "db.sqlite3", experiments, clock=StepClock())
    view = store.create_session("crepitus_rating", "P01", "experimenter", seed=2)
    store.close()
    (experiments / "crepitus_rating.toml").write_text(
        source.replace("trial_seconds = 60.0", "trial_seconds = 30.0")
    )
    reopened = SessionService(tmp_path / "db.sqlite3", experiments, clock=StepClock())
    assert reopened.get_session(view.session_id).trial_seconds == 60.0
    assert reopened.get_session(view.session_id).trials == view.trials
    reopened.close()


@pytest.mark.parametrize("experiment", ["crepitus_rating", "crepitus_wide"])
def test_interrupting_the_very_last_trial_requeues_it(
    service: SessionService, experiment: str
) -> None:
    view = service.create_session(experiment, "P01", "experimenter", seed=4)
    sid = view.session_id
    for trial in view.trials[:-1]:
        service.void_trial(sid, trial.trial_id, "skip", "experimenter")
    last = service.start_trial(sid, "experimenter")
    after = service.interrupt_trial(sid, "fault", "system")
    assert after.state is SessionState.READY
    assert after.current_trial is not None
    assert after.current_trial.repeat_of == last.trial_id
    assert after.trials[-1] == after.current_trial
    tid = run_to_rating(service, sid)
    assert service.submit_rating(sid, tid, 1.5, "k", "participant").session_state is (
        SessionState.COMPLETED
    )


def test_voiding_the_awaited_trial_while_paused_resumes_to_ready(
    service: SessionService,
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    service.pause(view.session_id, "experimenter")
    paused = service.void_trial(view.session_id, tid, "bad trial", "experimenter")
    assert (paused.state, paused.paused_from) == (SessionState.PAUSED, SessionState.READY)
    assert service.resume(view.session_id, "experimenter").state is SessionState.READY
