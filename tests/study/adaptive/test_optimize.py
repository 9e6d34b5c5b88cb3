"""The optimize chooser: pure, replayable from its JSON state, and finding a clear optimum."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeSpec
from backend.study.adaptive.simulate import optimize_session, rater
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import load_surface
from backend.study.errors import RatingRejected
from tests.study.adaptive.conftest import SURFACES


def _run(spec: OptimizeSpec, answers: int, seed: int = 3) -> optimize.OptimizeState:
    surface = load_surface(SURFACES / "interior.csv", tuple(spec.parameters))
    rate = rater(spec, 0.3)
    rng = np.random.default_rng(seed)
    state = optimize.start(spec)
    for _ in range(answers):
        stimulus = optimize.next_trial(state)
        state = optimize.update(state, optimize.Answer(stimulus, rate(surface.mean(stimulus), rng)))
    return state


def test_state_round_trips_through_json_and_gives_the_same_next_trial(
    best_spec: OptimizeSpec,
) -> None:
    state = _run(best_spec, 12)
    stored = json.dumps(state.to_dict())
    restored = optimize.OptimizeState.from_dict(json.loads(stored))
    assert restored == state
    assert optimize.next_trial(restored) == optimize.next_trial(state)


def test_rebuilding_from_the_answer_history_replays_every_trial(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, 12)
    rebuilt = optimize.start(best_spec)
    for answer in state.history:
        # The chooser, asked at each step of the replay, proposes what was presented then.
        assert optimize.next_trial(rebuilt) == dict(answer.stimulus)
        rebuilt = optimize.update(rebuilt, answer)
    assert optimize.next_trial(rebuilt) == optimize.next_trial(state)


def test_first_trials_are_a_seeded_space_filling_set(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, best_spec.optimize.initial_trials)
    space = ParameterSpace.of(best_spec)
    u = np.array([space.to_unit(dict(a.stimulus)) for a in state.history])
    # Each axis is covered in both halves; a different seed gives other points.
    assert np.all(u.min(axis=0) < 0.5) and np.all(u.max(axis=0) > 0.5)
    other = OptimizeSpec.model_validate({**best_spec.model_dump(), "seed": 2})
    assert optimize.next_trial(optimize.start(other)) != optimize.next_trial(
        optimize.start(best_spec)
    )


def test_every_stimulus_stays_in_the_box(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, 14)
    for answer in state.history:
        for symbol, value in answer.stimulus.items():
            parameter = best_spec.parameters[symbol]
            assert parameter.lower <= value <= parameter.upper


def test_update_rejects_off_scale_ratings_and_foreign_stimuli(best_spec: OptimizeSpec) -> None:
    state = optimize.start(best_spec)
    stimulus = optimize.next_trial(state)
    with pytest.raises(RatingRejected, match=r"not on the 0\.05 grid"):
        optimize.update(state, optimize.Answer(stimulus, 2.03))
    with pytest.raises(RatingRejected, match="outside the design box"):
        optimize.update(state, optimize.Answer({**stimulus, "T_smax": 2.0}, 2.0))
    with pytest.raises(RatingRejected, match="expected"):
        optimize.update(state, optimize.Answer({"T_k": 0.1}, 2.0))


def test_a_few_sessions_recover_a_clear_optimum(best_spec: OptimizeSpec) -> None:
    surface = load_surface(SURFACES / "interior.csv", tuple(best_spec.parameters))
    best = surface.best({s: (p.lower, p.upper) for s, p in best_spec.parameters.items()})
    regrets = []
    for seed in range(3):
        recommendation, trials = optimize_session(
            best_spec, surface, 0.3, np.random.default_rng(seed)
        )
        assert trials == best_spec.budget
        assert recommendation.lower <= recommendation.mean <= recommendation.upper
        regrets.append(best - surface.mean(recommendation.stimulus))
    # The interior surface spans 1.3–2.6; the paper's grid cells miss its top by ≥ 0.25.
    assert float(np.median(regrets)) < 0.25


def test_group_mode_shares_the_surface_and_separates_offsets(best_spec: OptimizeSpec) -> None:
    surface = load_surface(SURFACES / "interior.csv", tuple(best_spec.parameters))
    rate = rater(best_spec, 0.1)
    rng = np.random.default_rng(5)
    offsets = {"A": 0.3, "B": -0.3}
    group = OptimizeSpec.model_validate({**best_spec.model_dump(), "budget": 40})
    state = optimize.start(group)
    for trial in range(30):
        who = "A" if trial % 2 == 0 else "B"
        stimulus = optimize.next_trial(state, who)
        rating = rate(surface.mean(stimulus) + offsets[who], rng)
        state = optimize.update(state, optimize.Answer(stimulus, rating, who))
    a = optimize.recommend(state, "A")
    b = optimize.recommend(state, "B")
    shared = optimize.recommend(state)
    assert a.stimulus == b.stimulus == shared.stimulus  # an offset does not move the optimum
    assert a.mean - b.mean == pytest.approx(0.6, abs=0.2)


def test_stopping_rule_ends_a_session_early_on_a_flat_surface(best_spec: OptimizeSpec) -> None:
    eager = OptimizeSpec.model_validate({
        **best_spec.model_dump(),
        "optimize": {
            **best_spec.optimize.model_dump(),
            "stop_probability": 0.5,
            "stop_tolerance": 0.3,
            "signal_sd": 0.2,
            # EI spreads its trials over a flat surface (also to the box's corners, which the
            # stopping probability weighs); KG stays where the recommendation could move.
            "acquisition": "ei",
        },
    })
    state = optimize.start(eager)
    while not optimize.finished(state):
        state = optimize.update(state, optimize.Answer(optimize.next_trial(state), 2.0))
    assert len(state.history) < eager.budget
    assert optimize.recommend(state).probability_best > 0.5
