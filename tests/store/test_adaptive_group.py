"""Group-mode ``optimize`` sessions in the store: the sessions of one design share one surrogate
(each answer with its participant's offset), a design in individual mode does not, a voided
rating leaves the pool, the budget stays per session, and analysis pools the same answers."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.store import adaptive
from backend.store.public import DB_FILENAME, read_adaptive
from backend.store.service import SessionService
from backend.study.adaptive import optimize
from backend.study.adaptive.lab import load_all_designs
from backend.study.errors import DesignError
from backend.study.states import SessionState
from tests.store.helpers import StepClock
from tests.utils.adaptive_lab import adaptive_experiments, rating_of

BUDGET = 5
GROUP = "adaptive_group"
ALONE = "adaptive_alone"


@pytest.fixture
def experiments(tmp_path: Path) -> Path:
    folder = tmp_path / "experiments"
    adaptive_experiments(folder, budget=BUDGET, initial_trials=2, name=GROUP, group=True)
    return adaptive_experiments(folder, budget=BUDGET, initial_trials=2, name=ALONE)


def open_service(tmp_path: Path, experiments: Path) -> SessionService:
    return SessionService(tmp_path / "data" / DB_FILENAME, experiments, clock=StepClock())


def answer_next(service: SessionService, session_id: str, key: str) -> dict[str, float]:
    trial = service.start_trial(session_id, "experimenter")
    service.end_trial(session_id, "experimenter")
    params = trial.params.as_symbols()
    service.submit_rating(session_id, trial.trial_id, rating_of(params), key, "participant")
    return params


def offline_next(row: adaptive.ChooserRow, participant: str) -> dict[str, float]:
    """The pure chooser's next stimulus on the persisted pool, budget counted per session."""
    state = optimize.OptimizeState.from_dict(row.state)
    others = row.answers - int(row.state["pool"]["own"])
    spec = state.spec.model_copy(update={"budget": state.spec.budget + others})
    return optimize.next_trial(optimize.OptimizeState(spec, state.history), participant)


def test_two_sessions_of_a_group_design_share_one_surrogate_and_a_third_design_does_not(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    first = service.create_session(GROUP, "P01", "experimenter").session_id
    second = service.create_session(GROUP, "P02", "experimenter").session_id
    alone = service.create_session(ALONE, "P03", "experimenter").session_id
    for n in range(2):
        answer_next(service, first, f"a-{n}")
    answer_next(service, alone, "c-0")
    answer_next(service, second, "b-0")
    design, row = service.adaptive_state(second)
    assert design.pooled
    history = row.state["history"]
    # the pool in commit order: P01's two answers, then P02's (P03's design is not pooled)
    assert [(a["participant"], a["session"]) for a in history] == [
        ("P01", first), ("P01", first), ("P02", second)
    ]  # fmt: skip
    assert row.state["pool"] == {
        "participant": "P02", "own": 1, "sessions": 2, "participants": 2,
        "through_rating": row.state["pool"]["through_rating"],
    }  # fmt: skip
    assert row.answers == 3
    # the next trial planned for P02 is the pure chooser's on the persisted pool
    pending = service.get_session(second).current_trial
    assert pending is not None
    expected = design.params_of(offline_next(row, "P02"))
    assert pending.params.as_symbols() == pytest.approx(expected)
    # the design in individual mode holds its own answer only
    alone_design, alone_row = service.adaptive_state(alone)
    assert not alone_design.pooled
    assert [a["participant"] for a in alone_row.state["history"]] == ["P03"]
    assert "pool" not in alone_row.state
    # P01's own state is the snapshot of its last answer: P02's answer enters at its next one
    _, first_row = service.adaptive_state(first)
    assert first_row.answers == 2
    answer_next(service, first, "a-2")
    _, first_row = service.adaptive_state(first)
    assert [a["participant"] for a in first_row.state["history"]] == ["P01", "P01", "P02", "P01"]


def test_a_voided_rating_leaves_the_pool_and_the_budget_stays_per_session(
    tmp_path: Path, experiments: Path
) -> None:
    service = open_service(tmp_path, experiments)
    first = service.create_session(GROUP, "P01", "experimenter").session_id
    second = service.create_session(GROUP, "P02", "experimenter").session_id
    for n in range(BUDGET):
        answer_next(service, first, f"a-{n}")
    assert service.get_session(first).state is SessionState.COMPLETED
    voided = next(t for t in service.get_session(first).trials if t.status == "rated")
    service.void_trial(first, voided.trial_id, "participant sneezed", "experimenter")
    answer_next(service, second, "b-0")
    _, row = service.adaptive_state(second)
    assert row.answers == BUDGET  # P01's four counted answers and P02's first
    assert sum(a["participant"] == "P01" for a in row.state["history"]) == BUDGET - 1
    # P02 gets its whole budget, though the pool holds more than a budget's answers
    for n in range(1, BUDGET):
        assert service.get_session(second).state is not SessionState.COMPLETED
        answer_next(service, second, f"b-{n}")
    view = service.get_session(second)
    assert view.state is SessionState.COMPLETED
    assert sum(t.status == "rated" for t in view.trials) == BUDGET
    _, row = service.adaptive_state(second)
    assert row.state["pool"]["own"] == BUDGET and row.answers == 2 * BUDGET - 1


def test_analysis_pools_each_answer_once_as_the_lab_does(
    tmp_path: Path, experiments: Path
) -> None:
    from analysis.adaptive import analyze_optimize

    service = open_service(tmp_path, experiments)
    first = service.create_session(GROUP, "P01", "experimenter").session_id
    second = service.create_session(GROUP, "P02", "experimenter").session_id
    for n in range(3):
        answer_next(service, first, f"a-{n}")
        answer_next(service, second, f"b-{n}")
    records = [r for r in read_adaptive(tmp_path / "data") if r.experiment == GROUP]
    assert [len(r.state["history"]) for r in records] == [3, 3]  # each its own answers
    assert all("pool" not in r.state for r in records)
    result = analyze_optimize(records)
    _, last = service.adaptive_state(second)  # answered last: its pool holds every answer
    lab_group = optimize.recommend(optimize.OptimizeState.from_dict(last.state))
    assert result["group"].answers == 6
    assert result["group"].stimulus == pytest.approx(lab_group.stimulus, rel=1e-6)
    assert result["group"].mean == pytest.approx(lab_group.mean, abs=1e-6)


def test_a_bad_mode_is_refused_naming_the_field(tmp_path: Path) -> None:
    folder = adaptive_experiments(tmp_path / "experiments", name="bad_mode", group=True)
    path = folder / "adaptive" / "bad_mode.toml"
    path.write_text(
        path.read_text(encoding="utf-8").replace('mode = "group"', 'mode = "pooled"'),
        encoding="utf-8",
    )
    designs, errors = load_all_designs(folder)
    assert "bad_mode" not in designs
    message = errors[str(path)]
    assert "mode:" in message and "'individual' or 'group'" in message
    with pytest.raises(DesignError, match="mode"):
        from backend.study.adaptive.lab import DEFAULT_LIMITS
        from backend.study.adaptive.schema import load_adaptive

        load_adaptive(path, DEFAULT_LIMITS)
