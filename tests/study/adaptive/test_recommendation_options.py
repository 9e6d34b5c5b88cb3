"""The recommendation's own options (``recommend_length_scale``, ``recommend_lcb``), that stored
states without them replay as before, and the held-out surface families 4 and 5 of the
benchmark (``benchmarks/adaptive.py``)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from backend.study.adaptive.space import ParameterSpace
from benchmarks.adaptive import SHAPES, family_surface, paper_cells
from tests.study.adaptive.test_knowledge_gradient import stored_without, with_options
from tests.study.adaptive.test_optimize import _run


def test_a_stored_state_without_the_recommendation_options_replays_as_before(
    best_spec: OptimizeSpec,
) -> None:
    defaults = OptimizeOptions()
    assert defaults.recommend_length_scale is None and defaults.recommend_lcb == 0.0
    state = _run(best_spec, 12)
    old = stored_without(state, "recommend_length_scale", "recommend_lcb")
    assert optimize.next_trial(old) == optimize.next_trial(state)
    assert optimize.recommend(old) == optimize.recommend(state)
    # the default recommendation is the chooser's own posterior-mean argmax over its candidates
    space = ParameterSpace.of(best_spec)
    model = optimize.fit_surrogate(state)
    candidates = optimize._recommend_candidates(state, space, model, -1)
    mean, _ = model.predict(candidates, -1)
    expected = space.from_unit(candidates[int(np.argmax(mean))])
    assert optimize.recommend(state).stimulus == expected


def test_a_recommendation_length_scale_changes_the_recommendation_not_the_trials(
    best_spec: OptimizeSpec,
) -> None:
    smooth = with_options(best_spec, recommend_length_scale=1.2)
    state = _run(best_spec, 16)
    other = optimize.OptimizeState(smooth, state.history)
    # the trials are chosen with the chooser's ℓ: the same next trial
    assert optimize.next_trial(other) == optimize.next_trial(state)
    # the recommendation is the argmax of the same prior with ℓ = 1.2
    space = ParameterSpace.of(smooth)
    same_prior = with_options(best_spec, length_scale=1.2)
    longer = optimize.fit_surrogate(optimize.OptimizeState(same_prior, state.history))
    candidates = optimize._recommend_candidates(other, space, longer, -1)
    mean, _ = longer.predict(candidates, -1)
    chosen = space.snap(candidates[int(np.argmax(mean))])
    rec = optimize.recommend(other)
    assert rec.stimulus == space.from_unit(chosen)
    m, s = longer.predict(chosen[None, :], -1)
    assert rec.mean == pytest.approx(float(m[0])) and rec.upper - rec.lower == pytest.approx(
        2 * 1.96 * float(s[0])
    )
    # a persisted state restarts to the same next trial and recommendation (kill -9)
    rebuilt = optimize.OptimizeState.from_dict(other.to_dict())
    assert rebuilt.spec.optimize.recommend_length_scale == 1.2
    assert optimize.next_trial(rebuilt) == optimize.next_trial(other)
    assert optimize.recommend(rebuilt) == rec


def test_the_final_trials_present_the_recommendation_of_its_own_surrogate(
    best_spec: OptimizeSpec,
) -> None:
    spec = with_options(best_spec, recommend_length_scale=1.0, recommend_lcb=1.0, final_trials=4)
    state = optimize.OptimizeState(spec, _run(best_spec, 17).history)  # trial 18 of 20 is final
    assert optimize.next_trial(state) == optimize.recommend(state).stimulus


def test_the_lcb_recommendation_trades_mean_for_certainty(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, 14)
    space = ParameterSpace.of(best_spec)
    plain = optimize.recommend(state)
    cautious = with_options(best_spec, recommend_lcb=2.0)
    careful = optimize.recommend(optimize.OptimizeState(cautious, state.history))
    model = optimize.fit_surrogate(state)

    def lcb(stimulus: dict[str, float]) -> float:
        m, s = model.predict(space.to_unit(stimulus)[None, :], -1)
        return float(m[0] - 2.0 * s[0])

    # the careful choice has no higher mean and no lower mean − 2 SD (up to snapping)
    assert careful.mean <= plain.mean + 1e-6
    assert lcb(careful.stimulus) >= lcb(plain.stimulus) - 1e-3
    with pytest.raises(ValueError):
        OptimizeOptions(recommend_lcb=-1.0)
    with pytest.raises(ValueError):
        OptimizeOptions(recommend_length_scale=0.0)


def test_family_4_is_the_same_generator_with_its_own_seed() -> None:
    grid = np.array(list(itertools.product(np.linspace(0.0, 1.0, 6), repeat=3)))
    four, three = family_surface(4, 5, 3), family_surface(3, 5, 3)
    values = np.array([four(u) for u in grid])
    assert values.min() >= 1.0 and values.max() <= 3.0
    assert any(abs(four(u) - three(u)) > 0.05 for u in grid)


@pytest.mark.parametrize("index", range(4))
def test_family_5_surfaces_have_their_shape(best_spec: OptimizeSpec, index: int) -> None:
    cells = paper_cells(best_spec)
    assert cells.shape == (27, 3) and np.all((cells >= 0) & (cells <= 1))
    mean = family_surface(5, index, 3, cells)
    grid = np.array(list(itertools.product(np.linspace(0.0, 1.0, 11), repeat=3)))
    values = np.array([mean(u) for u in grid])
    assert values.min() >= 1.0 and values.max() <= 3.0
    assert 2.3 <= values.max() <= 2.95 and values.max() - values.min() >= 0.5
    # little of the box is within 0.1 of the top (a crest, a plateau's edge, a peak)
    assert float(np.mean(values >= values.max() - 0.1)) < 0.1
    if SHAPES[index] == "near_cell":  # a paper cell is nearly the best
        assert max(mean(c) for c in cells) >= values.max() - 0.05
    # another index of the family is another surface
    assert any(abs(family_surface(5, index + 4, 3, cells)(u) - mean(u)) > 0.05 for u in grid)
    with pytest.raises(ValueError, match="paper grid"):
        family_surface(5, index, 3)


def test_family_6_mixes_shapes_with_its_own_ranges() -> None:
    grid = np.array(list(itertools.product(np.linspace(0.0, 1.0, 11), repeat=3)))
    tops, spreads, on_boundary = [], [], 0
    for index in range(8):
        mean = family_surface(6, index, 3)
        values = np.array([mean(u) for u in grid])
        assert values.min() >= 1.0 and values.max() <= 3.0
        tops.append(values.max())
        spreads.append(values.max() - values.min())
        best = grid[int(np.argmax(values))]
        on_boundary += bool(np.any((best == 0.0) | (best == 1.0)))
        # another seed (family 4, the same index) is another surface
        assert any(abs(family_surface(4, index, 3)(u) - mean(u)) > 0.05 for u in grid)
    assert all(2.25 <= t <= 3.0 for t in tops)
    assert min(spreads) < 0.7 or max(spreads) > 1.4  # its ranges go beyond families 1-5's
    assert on_boundary >= 4  # faces, edges and corners: 3 of every 4 are aimed outside
