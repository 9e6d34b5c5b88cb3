"""Adaptive ``optimize`` sessions in the store: the trial list grows after each answer, the
chooser state is persisted with it, and a restart at any step plans the same next trial."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from backend.study.adaptive import optimize
from backend.study.errors import InvalidTransition
from backend.study.states import SessionState, TrialStatus
from tests.store.helpers import StepClock
from tests.utils.adaptive_lab import QUICK, adaptive_experiments, rating_of

BUDGET = 7


@pytest.fixture
def experiments(tmp_path: Path) -> Path:
    return adaptive_experiments(tmp_path / "experiments", budget=BUDGET, initial_trials=3)


def open_service(tmp_path: Path, experiments: Path) -> SessionService:
    return SessionService(tmp_path / "data" / DB_FILENAME, experiments, clock=StepClock())


def answer_next(service: SessionService, session_id: str, key: str) -> dict[str, float]:
    """Run the next trial and rate it by :func:`rating_of`; returns its full parameters."""
    trial = service.start_trial(session_id, "experimenter")
    service.end_trial(session_id, "experimenter")
    params = trial.params.as_symbols()
    service.submit_rating(session_id, trial.trial_id, rating_of(params), key, "participant")
    return params


def offline_sequence(
    service: SessionService, session_id: str, count: int
) -> list[dict[str, float]]:
    """The stimuli the pure chooser gives for the same design and the same rater."""
    design, _ = service.adaptive_state(session_id)
    state = optimize.start(design.adaptive)
    out = []
    for _ in range(count):
        stimulus = optimize.next_trial(state, "P01")
        params = design.params_of(stimulus)
        out.append(params)
        state = optimize.update(state, optimize.Answer(stimulus, rating_of(params), "P01"))
    return out


def test_a_session_grows_one_trial_per_answer_and_completes_at_the_budget(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    names = {e.name for e in service.list_experiments()}
    assert {QUICK, "crepitus_rating"} <= names
    view = service.create_session(QUICK, "P01", "experimenter")
    assert len(view.trials) == 1 and view.planned_trials == BUDGET
    assert view.trials[0].status is TrialStatus.PENDING
    presented = []
    for n in range(BUDGET):
        presented.append(answer_next(service, view.session_id, f"key-{n}"))
        after = service.get_session(view.session_id)
        _, row = service.adaptive_state(view.session_id)
        assert row.answers == n + 1  # persisted with the answer
        assert [a["rating"] for a in row.state["history"]] == [
            rating_of(p) for p in presented
        ]
        if n + 1 < BUDGET:
            assert after.state is SessionState.READY
            assert len(after.trials) == n + 2  # exactly one more trial, pending
            assert after.current_trial is not None
            assert after.current_trial.status is TrialStatus.PENDING
        else:
            assert after.state is SessionState.COMPLETED
            assert len(after.trials) == BUDGET
    assert presented == offline_sequence(service, view.session_id, BUDGET)
    with pytest.raises(InvalidTransition):
        service.start_trial(view.session_id, "experimenter")
    service.close()


def test_a_restart_between_the_commit_and_the_choice_plans_the_same_trial(
    tmp_path: Path, experiments: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    service = open_service(tmp_path, experiments)
    session_id = service.create_session(QUICK, "P01", "experimenter").session_id
    for n in range(4):
        answer_next(service, session_id, f"key-{n}")
    # the 5th answer commits, then the process "dies" before the chooser runs
    monkeypatch.setattr(SessionService, "plan_next", lambda self, sid: None)
    answer_next(service, session_id, "key-4")
    stalled = service.get_session(session_id)
    assert stalled.state is SessionState.READY and stalled.current_trial is None
    service.close()
    monkeypatch.undo()
    restarted = open_service(tmp_path, experiments)
    planned = restarted.get_session(session_id).current_trial
    assert planned is not None and planned.status is TrialStatus.PENDING
    expected = offline_sequence(restarted, session_id, 6)
    assert planned.params.as_symbols() == expected[5]
    actions = [e.action for e in restarted.audit_log(session_id)]
    assert actions.count("plan_trial") == 5  # four before the "crash", one at the restart
    restarted.close()


def test_a_voided_rating_leaves_the_chooser_and_buys_one_more_trial(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    session_id = service.create_session(QUICK, "P01", "experimenter").session_id
    for n in range(3):
        answer_next(service, session_id, f"key-{n}")
    second = service.get_session(session_id).trials[1]
    service.void_trial(session_id, second.trial_id, "participant sneezed", "experimenter")
    _, row = service.adaptive_state(session_id)
    assert row.answers == 2
    kept = [t.params.as_symbols()["T_smax"] for t in service.get_session(session_id).trials]
    assert [a["stimulus"]["T_smax"] for a in row.state["history"]] == [kept[0], kept[2]]
    n = 3
    while service.get_session(session_id).state is not SessionState.COMPLETED:
        answer_next(service, session_id, f"key-{n}")
        n += 1
    final = service.get_session(session_id)
    assert sum(t.status is TrialStatus.RATED for t in final.trials) == BUDGET
    assert sum(t.status is TrialStatus.VOIDED for t in final.trials) == 1
    service.close()


def test_an_interrupted_trial_is_presented_again_with_the_same_stimulus(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    session_id = service.create_session(QUICK, "P01", "experimenter").session_id
    answer_next(service, session_id, "key-0")
    cut = service.start_trial(session_id, "experimenter")
    view = service.interrupt_trial(session_id, "e-stop", "experimenter")
    assert view.state is SessionState.READY
    again = view.current_trial
    assert again is not None and again.repeat_of == cut.trial_id
    assert again.params == cut.params
    _, row = service.adaptive_state(session_id)
    assert row.answers == 1
    service.close()


def test_the_stopping_rule_completes_a_session_before_its_budget(tmp_path: Path) -> None:
    # a tolerance as wide as the scale: the incumbent is "within it of the best" at once
    folder = adaptive_experiments(tmp_path / "experiments", budget=12, initial_trials=2)
    path = folder / "adaptive" / f"{QUICK}.toml"
    text = path.read_text(encoding="utf-8")
    text = text.replace("stop_probability = 1.0", "stop_probability = 0.5").replace(
        "stop_tolerance = 0.1", "stop_tolerance = 5.0"
    )
    path.write_text(text, encoding="utf-8")
    service = open_service(tmp_path, folder)
    session_id = service.create_session(QUICK, "P01", "experimenter").session_id
    answer_next(service, session_id, "key-0")
    answer_next(service, session_id, "key-1")
    view = service.get_session(session_id)
    assert view.state is SessionState.COMPLETED
    assert len(view.trials) == 2
    _, row = service.adaptive_state(session_id)
    assert row.stop_reason is not None and "stopping rule" in row.stop_reason
    assert service.audit_log(session_id)[-1].action == "adaptive_stop"
    service.close()


def test_the_stored_design_is_the_adaptive_file_and_grid_sessions_are_untouched(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    adaptive_view = service.create_session(QUICK, "P01", "experimenter")
    design, row = service.adaptive_state(adaptive_view.session_id)
    assert row.state["design"]["kind"] == "optimize"
    assert json.loads(design.to_json())["budget"] == BUDGET
    assert adaptive_view.seed == design.adaptive.seed
    grid = service.create_session("crepitus_rating", "P02", "experimenter", seed=3)
    assert len(grid.trials) == 54
    with pytest.raises(Exception, match="not an adaptive one"):
        service.adaptive_state(grid.session_id)
    service.close()


def test_the_stored_state_is_the_choosers_own_format(tmp_path: Path, experiments: Path) -> None:
    service = open_service(tmp_path, experiments)
    session_id = service.create_session(QUICK, "P01", "experimenter").session_id
    presented = [answer_next(service, session_id, f"key-{n}") for n in range(2)]
    design, row = service.adaptive_state(session_id)
    state = optimize.OptimizeState.from_dict(row.state)
    assert state.to_dict() == row.state
    assert [dict(a.stimulus) for a in state.history] == [design.stimulus_of(p) for p in presented]
    service.close()
