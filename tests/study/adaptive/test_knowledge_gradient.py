"""The knowledge-gradient acquisition (``acquisition = "kg"``) and the final trials."""

from __future__ import annotations

import numpy as np
import pytest

from backend.study.adaptive import knowledge_gradient as kg
from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeSpec
from backend.study.adaptive.space import ParameterSpace
from tests.study.adaptive.test_optimize import _run


def with_options(spec: OptimizeSpec, **options: object) -> OptimizeSpec:
    return OptimizeSpec.model_validate(
        {**spec.model_dump(), "optimize": {**spec.optimize.model_dump(), **options}}
    )


def stored_without(state: optimize.OptimizeState, *keys: str) -> optimize.OptimizeState:
    """``state`` as persisted before its design's ``[optimize]`` options ``keys`` existed,
    read back."""
    stored = state.to_dict()
    for key in keys:
        del stored["design"]["optimize"][key]
    return optimize.OptimizeState.from_dict(stored)


def test_cross_covariance_is_the_gps_posterior_covariance(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, 12)
    model = optimize.fit_surrogate(state)
    rng = np.random.default_rng(1)
    u, v = rng.uniform(0, 1, (7, 3)), rng.uniform(0, 1, (5, 3))
    both = np.vstack([u, v])
    _, cov = model.model.predict(np.hstack([both, np.full((12, 1), -1.0)]), return_cov=True)
    assert model.cross_covariance(u, v) == pytest.approx(cov[:7, 7:], abs=1e-9)


def test_kg_is_replayable_and_stays_in_the_box(best_spec: OptimizeSpec) -> None:
    spec = with_options(best_spec, acquisition="kg")
    state = _run(spec, 12)
    again = optimize.OptimizeState.from_dict(state.to_dict())
    chosen = optimize.next_trial(state)
    assert optimize.next_trial(again) == chosen
    u = ParameterSpace.of(spec).to_unit(chosen)
    assert np.all((u >= 0) & (u <= 1))


def test_kg_gain_is_never_negative_and_positive_where_a_rating_can_move_the_best(
    best_spec: OptimizeSpec,
) -> None:
    state = _run(with_options(best_spec, acquisition="kg"), 12)
    model = optimize.fit_surrogate(state)
    candidates = np.random.default_rng(2).uniform(0, 1, (600, 3))
    mean, sd = model.predict(candidates)
    score = kg.knowledge_gradient(model, candidates, mean, sd, -1, 0.3)
    scored = np.isfinite(score)
    assert scored.sum() == min(kg.KG_SHORTLIST, len(candidates))
    assert np.all(score[scored] >= -1e-9)
    assert score[scored].max() > 1e-3  # after 12 noisy ratings some rating can move the best


def test_final_trials_present_the_recommendation(best_spec: OptimizeSpec) -> None:
    spec = with_options(best_spec, final_trials=2)
    state = _run(spec, spec.budget - 2)
    chosen = optimize.next_trial(state)
    assert chosen == optimize.recommend(state).stimulus


def test_initial_and_final_trials_must_fit_the_budget(best_spec: OptimizeSpec) -> None:
    with pytest.raises(ValueError, match=r"initial_trials \+ optimize.final_trials \(21\)"):
        with_options(best_spec, final_trials=13)
