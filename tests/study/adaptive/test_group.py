"""Group mode as one session sees it: the pool's history, the session's own budget, last
trials and stopping rule (:mod:`backend.study.adaptive.group`)."""

from __future__ import annotations

import pytest

from backend.study.adaptive import group, optimize
from backend.study.adaptive.schema import OptimizeSpec


def flat_pool(spec: OptimizeSpec, answers: int, participant: str = "P01") -> optimize.OptimizeState:
    """``answers`` ratings of 2.0 by ``participant`` at the chooser's own choices."""
    state = optimize.start(spec)
    for _ in range(answers):
        stimulus = optimize.next_trial(state, participant)
        state = optimize.update(state, optimize.Answer(stimulus, 2.0, participant))
    return state


def eager(spec: OptimizeSpec) -> OptimizeSpec:
    """A design whose stopping rule holds soon on a flat surface (with expected improvement,
    which rates the box's corners; the knowledge gradient does not, so it runs the budget)."""
    return OptimizeSpec.model_validate({
        **spec.model_dump(),
        "mode": "group",
        "optimize": {**spec.optimize.model_dump(), "stop_probability": 0.5,
                     "stop_tolerance": 0.3, "signal_sd": 0.2, "acquisition": "ei"},
    })  # fmt: skip


def test_the_budget_counts_the_sessions_own_answers(best_spec: OptimizeSpec) -> None:
    pool = flat_pool(best_spec, best_spec.budget + 3)  # another participant's whole session
    assert optimize.finished(pool)  # the chooser alone would count the pool
    assert not group.finished(pool, 0)
    assert not group.finished(pool, best_spec.budget - 1)
    assert group.finished(pool, best_spec.budget)
    raised = group.session_state(pool, 3)
    assert raised.spec.budget == best_spec.budget + best_spec.budget
    assert raised.history == pool.history
    assert group.session_state(pool, len(pool.history)) is pool
    with pytest.raises(ValueError, match="own answers 99"):
        group.session_state(pool, 99)


def test_the_last_trials_fall_on_the_sessions_own_trial_numbers(best_spec: OptimizeSpec) -> None:
    spec = OptimizeSpec.model_validate({
        **best_spec.model_dump(), "optimize": {**best_spec.optimize.model_dump(), "final_trials": 2}
    })  # fmt: skip
    pool = flat_pool(spec, spec.budget)
    best = optimize.recommend(pool).stimulus
    # a new participant's first trial after a full session is not the recommendation's repeat
    # (the chooser alone, counting 20 answers, would be in its last trials)
    assert optimize.next_trial(pool, "P02") == pytest.approx(best, rel=1e-3)
    assert group.next_trial(pool, 0, "P02") != pytest.approx(best, rel=1e-3)


def test_a_pool_that_knows_the_best_does_not_end_a_new_session_at_once(
    best_spec: OptimizeSpec,
) -> None:
    spec = eager(best_spec)
    state = optimize.start(spec)
    while not optimize.finished(state):
        state = optimize.update(state, optimize.Answer(optimize.next_trial(state), 2.0, "P01"))
    assert len(state.history) < spec.budget  # P01's session stopped by the rule
    first = optimize.update(state, optimize.Answer(group.next_trial(state, 0, "P02"), 2.0, "P02"))
    assert optimize.finished(group.session_state(first, 1))  # the rule holds on the pool
    assert not group.finished(first, 1)  # but P02 has its own start first
    own = spec.optimize.initial_trials
    later = first
    for k in range(1, own):
        answer = optimize.Answer(group.next_trial(later, k, "P02"), 2.0, "P02")
        later = optimize.update(later, answer)
    assert group.finished(later, own)
