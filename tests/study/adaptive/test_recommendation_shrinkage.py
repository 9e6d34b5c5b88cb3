"""The recommendation options of session 8 (``recommend_noise_sd``, ``recommend_sd_ratio``): what
each chooses, that the trials are unchanged, that a persisted state restarts to the same next
trial and recommendation, and that a stored state without them replays as before."""

from __future__ import annotations

import numpy as np
import pytest

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from backend.study.adaptive.space import ParameterSpace
from tests.study.adaptive.test_knowledge_gradient import stored_without, with_options
from tests.study.adaptive.test_optimize import _run


def test_a_stored_state_without_the_session_8_options_replays_as_before(
    best_spec: OptimizeSpec,
) -> None:
    defaults = OptimizeOptions()
    assert defaults.recommend_noise_sd is None and defaults.recommend_sd_ratio is None
    state = _run(best_spec, 13)
    old = stored_without(state, "recommend_noise_sd", "recommend_sd_ratio")
    assert optimize.next_trial(old) == optimize.next_trial(state)
    assert optimize.recommend(old) == optimize.recommend(state)


def test_a_recommendation_noise_sd_reads_a_more_shrunk_posterior(best_spec: OptimizeSpec) -> None:
    shrunk = with_options(best_spec, recommend_noise_sd=0.6)
    state = _run(best_spec, 16)
    other = optimize.OptimizeState(shrunk, state.history)
    assert optimize.next_trial(other) == optimize.next_trial(state)  # the trials: σ = 0.3
    space = ParameterSpace.of(shrunk)
    noisier = optimize.fit_surrogate(optimize.OptimizeState(
        with_options(best_spec, noise_sd=0.6), state.history
    ))  # fmt: skip
    candidates = optimize._recommend_candidates(other, space, noisier, -1)
    mean, _ = noisier.predict(candidates, -1)
    rec = optimize.recommend(other)
    assert rec.stimulus == space.from_unit(space.snap(candidates[int(np.argmax(mean))]))
    # more noise shrinks the posterior mean toward the ratings' mean: a smaller spread
    plain = optimize.fit_surrogate(state)
    assert np.ptp(mean) < np.ptp(plain.predict(candidates, -1)[0])
    rebuilt = optimize.OptimizeState.from_dict(other.to_dict())  # kill -9 and a restart
    assert rebuilt.spec.optimize.recommend_noise_sd == 0.6
    assert optimize.next_trial(rebuilt) == optimize.next_trial(other)
    assert optimize.recommend(rebuilt) == rec


def test_a_maximum_sd_restricts_the_recommendation_to_well_measured_candidates(
    best_spec: OptimizeSpec,
) -> None:
    state = _run(best_spec, 14)
    space = ParameterSpace.of(best_spec)
    model = optimize.fit_surrogate(state)
    candidates = optimize._recommend_candidates(state, space, model, -1)
    mean, sd = model.predict(candidates, -1)
    # the unrestricted argmax is excluded: a ratio just below its SD's
    ratio = 0.98 * float(sd[int(np.argmax(mean))] / sd.min())
    assert ratio > 1.0 and 0 < np.sum(sd <= ratio * sd.min()) < len(sd)
    restricted = with_options(best_spec, recommend_sd_ratio=ratio)
    careful = optimize.OptimizeState(restricted, state.history)
    assert optimize.next_trial(careful) == optimize.next_trial(state)
    allowed = np.flatnonzero(sd <= ratio * sd.min())
    expected = candidates[allowed[int(np.argmax(mean[allowed]))]]
    assert optimize.recommend(careful).stimulus == space.from_unit(space.snap(expected))
    assert optimize.recommend(careful).stimulus != optimize.recommend(state).stimulus
    # ratio 1: the best-measured candidate alone
    strict = optimize.OptimizeState(with_options(best_spec, recommend_sd_ratio=1.0), state.history)
    lowest = candidates[int(np.argmin(sd))]
    assert optimize.recommend(strict).stimulus == space.from_unit(space.snap(lowest))
    rebuilt = optimize.OptimizeState.from_dict(careful.to_dict())
    assert optimize.recommend(rebuilt) == optimize.recommend(careful)
    for bad in ({"recommend_sd_ratio": 0.9}, {"recommend_noise_sd": -0.1}):
        with pytest.raises(ValueError):
            OptimizeOptions.model_validate(bad)
