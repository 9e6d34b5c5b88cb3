"""The chooser's boundary candidates, its default acquisition, and the held-out surface family."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from backend.study.adaptive.space import ParameterSpace, projections
from benchmarks.adaptive import PLACES, family_surface
from tests.study.adaptive.test_knowledge_gradient import with_options
from tests.study.adaptive.test_optimize import _run


def test_projections_put_a_point_on_every_face_edge_and_corner() -> None:
    point = np.array([0.3, 0.6, 0.8])
    rows = projections(point)
    assert len({tuple(r) for r in rows}) == 3**3 - 1
    for row in rows:
        moved = [i for i in range(3) if row[i] != point[i]]
        assert moved and all(row[i] in (0.0, 1.0) for i in moved)
    corners = {tuple(c) for c in itertools.product((0.0, 1.0), repeat=3)}
    assert corners <= {tuple(r) for r in rows}


def test_the_recommendation_weighs_the_box_boundary(best_spec: OptimizeSpec) -> None:
    # Ratings rising along every axis: the recommendation's candidates hold the box's upper
    # corner (no random candidate set does), and the chosen stimulus is on the boundary.
    space = ParameterSpace.of(best_spec)
    state = optimize.start(best_spec)
    for _ in range(12):
        stimulus = optimize.next_trial(state)
        rating = round((1.0 + 2.0 * float(np.mean(space.to_unit(stimulus)))) / 0.05) * 0.05
        state = optimize.update(state, optimize.Answer(stimulus, round(rating, 2)))
    model = optimize.fit_surrogate(state)
    candidates = optimize._recommend_candidates(state, space, model, -1)
    assert np.any(np.all(candidates == 1.0, axis=1))
    chosen = space.to_unit(optimize.recommend(state).stimulus)
    assert np.any(np.isclose(chosen, 1.0, atol=1e-9))


@pytest.mark.parametrize("acquisition", ["ei", "ucb", "kg"])
def test_every_acquisition_replays_from_its_history(
    best_spec: OptimizeSpec, acquisition: str
) -> None:
    spec = with_options(best_spec, acquisition=acquisition)
    state = _run(spec, 11)
    rebuilt = optimize.OptimizeState.from_dict(state.to_dict())
    replay = optimize.start(spec)
    for answer in state.history:
        assert optimize.next_trial(replay) == dict(answer.stimulus)
        replay = optimize.update(replay, answer)
    assert optimize.next_trial(rebuilt) == optimize.next_trial(state)


def test_kg_is_the_default_and_a_stored_ei_design_stays_ei(best_spec: OptimizeSpec) -> None:
    assert OptimizeOptions().acquisition == "kg"
    # A design stored before the default changed names its acquisition and keeps it.
    stored = optimize.OptimizeState(with_options(best_spec, acquisition="ei")).to_dict()
    assert stored["design"]["optimize"]["acquisition"] == "ei"
    assert optimize.OptimizeState.from_dict(stored).spec.optimize.acquisition == "ei"
    # A file without the field is valid and gets the default.
    bare = best_spec.model_dump(mode="json")
    del bare["optimize"]["acquisition"]
    assert OptimizeSpec.model_validate(bare).optimize.acquisition == "kg"


@pytest.mark.parametrize("index", range(4))
def test_family_surfaces_have_their_optimum_where_they_say(index: int) -> None:
    mean = family_surface(2, index, 3)
    grid = np.array(list(itertools.product(np.linspace(0.0, 1.0, 11), repeat=3)))
    values = np.array([mean(u) for u in grid])
    assert values.min() >= 1.0 and values.max() <= 3.0
    assert 2.3 <= values.max() <= 2.95
    assert values.max() - values.min() >= 0.5
    top = grid[int(np.argmax(values))]
    on_bound = int(np.sum((top == 0.0) | (top == 1.0)))
    # interior: inside; face, edge, corner: the peak's centre is outside on 1, 2, 3 axes, so
    # the box's best lies on its boundary (the rotation and the ripple may move it along)
    if PLACES[index] == "interior":
        assert on_bound == 0
    else:
        assert on_bound >= 1
    # Another family gives another surface (held-out means not the tuning one).
    other = family_surface(1, index, 3)
    assert any(abs(other(u) - mean(u)) > 0.05 for u in grid[::50])


def test_the_benchmarks_prefix_runs_equal_runs_with_the_smaller_budget(
    best_spec: OptimizeSpec,
) -> None:
    # benchmarks/adaptive.py takes the 20-trial recommendation from the 54-trial run; that is
    # only right if a session's first trials do not depend on its budget
    from backend.study.adaptive.simulate import simulate_optimize
    from backend.study.adaptive.surface import load_surface
    from benchmarks.adaptive import NOISE_SD, grid_regrets, sessions_at
    from tests.study.adaptive.conftest import SURFACES

    surface = load_surface(SURFACES / "paper.csv", tuple(best_spec.parameters))
    prefix = sessions_at(best_spec, surface, [10, 13], 2)
    for budget in (10, 13):
        short = OptimizeSpec.model_validate({**best_spec.model_dump(), "budget": budget})
        result = simulate_optimize(short, surface, NOISE_SD, 2, seed=1)
        assert prefix[budget] == [s["regret"] for s in result["per_session"]]
        assert grid_regrets(short, surface, 2) == [
            result["true_best"] - s["baseline_true_mean"] for s in result["per_session"]
        ]
