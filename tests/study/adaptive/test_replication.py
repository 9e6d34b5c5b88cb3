"""The replication stage (``replicate_trials``): the last trials before ``final_trials``
re-present the top candidates, chosen by the knowledge gradient over that set; a stored state
replays to the same trial; a design without the option replays as before. And the benchmark's
``sessions_at`` equals separate full runs when the budget's last trials differ."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from backend.study.adaptive import knowledge_gradient as kg
from backend.study.adaptive import optimize, replication
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import load_surface
from benchmarks import adaptive_continue
from benchmarks.adaptive import branch_point, run_trials, sessions_at
from tests.study.adaptive.conftest import SURFACES
from tests.study.adaptive.test_knowledge_gradient import stored_without, with_options
from tests.study.adaptive.test_optimize import _run


def test_the_replication_stage_re_presents_a_top_candidate(best_spec: OptimizeSpec) -> None:
    spec = with_options(best_spec, replicate_trials=5, replicate_candidates=3)
    space = ParameterSpace.of(spec)
    before = _run(best_spec, spec.budget - 6)
    # before the stage the trials are the shipped chooser's
    assert optimize.next_trial(optimize.OptimizeState(spec, before.history)) == (
        optimize.next_trial(before)
    )
    state = _run(best_spec, spec.budget - 5)
    staged = optimize.OptimizeState(spec, state.history)
    model = optimize.fit_surrogate(staged)
    recommended = space.to_unit(optimize.recommend(staged).stimulus)
    presented = np.array([space.to_unit(dict(a.stimulus)) for a in state.history])
    top = replication.top_candidates(recommended, presented, model, -1, 3)
    # the recommendation first, then presented stimuli in order of posterior mean, spread out
    assert len(top) == 3
    assert np.array_equal(top[0], recommended)
    for point in top[1:]:
        assert any(np.allclose(point, p) for p in presented)
    distances = [np.linalg.norm(a - b) for i, a in enumerate(top) for b in top[i + 1 :]]
    assert min(distances) >= replication.REPLICATE_SPACING
    # the first presented stimulus kept is the one of best posterior mean
    best_presented = presented[int(np.argmax(model.predict(presented, -1)[0]))]
    assert np.linalg.norm(best_presented - recommended) >= replication.REPLICATE_SPACING
    assert np.array_equal(top[1], best_presented)
    means, _ = model.predict(top[1:], -1)
    assert list(means) == sorted(means, reverse=True)
    # the trial is the candidate of largest knowledge gradient over that set
    chosen = optimize.next_trial(staged)
    gains = kg.set_gain(model, top, -1, spec.optimize.noise_sd)
    assert np.all(gains >= -1e-9)
    assert chosen == space.from_unit(top[int(np.argmax(gains))])
    assert chosen == space.from_unit(replication.choose(top, model, -1, spec.optimize.noise_sd))
    # a stored state (kill -9, restart) gives the same trial
    assert optimize.next_trial(optimize.OptimizeState.from_dict(staged.to_dict())) == chosen


def test_the_set_gain_of_two_candidates_has_its_closed_form(best_spec: OptimizeSpec) -> None:
    state = _run(best_spec, 12)
    model = optimize.fit_surrogate(state)
    space = ParameterSpace.of(best_spec)
    presented = np.array([space.to_unit(dict(a.stimulus)) for a in state.history])
    mean, _ = model.predict(presented, -1)
    pair = presented[np.argsort(-mean)[:2]]
    gains = kg.set_gain(model, pair, -1, 0.3)
    # the posterior covariance from scikit-learn itself, not from the chooser's Cholesky path
    mu, cov = model.model.predict(np.hstack([pair, np.full((2, 1), -1.0)]), return_cov=True)
    for i in range(2):
        a = cov[i] / np.sqrt(cov[i, i] + 0.3**2)  # how a rating at i moves each mean, per Z
        gap, b = mu[0] - mu[1], abs(a[0] - a[1])
        # E[max(mu0 + a0 Z, mu1 + a1 Z)] − max(mu) = mu1 + gap Φ(gap/b) + b φ(gap/b) − max(mu)
        expected = mu[1] + gap * norm.cdf(gap / b) + b * norm.pdf(gap / b) - mu.max()
        assert gains[i] == pytest.approx(expected, rel=0.1)  # 20-node quadrature of a kink
    assert gains.max() > 1e-3


def test_replication_must_fit_the_budget_and_defaults_to_none(best_spec: OptimizeSpec) -> None:
    assert OptimizeOptions().replicate_trials == 0
    with pytest.raises(ValueError, match=r"replicate_trials \(21\)"):
        with_options(best_spec, replicate_trials=13)
    with pytest.raises(ValueError):
        OptimizeOptions(replicate_candidates=1)
    state = _run(best_spec, 15)
    old = stored_without(state, "replicate_trials", "replicate_candidates")
    assert optimize.next_trial(old) == optimize.next_trial(state)


def test_sessions_at_equals_full_runs_of_each_budget(best_spec: OptimizeSpec) -> None:
    spec = with_options(best_spec, replicate_trials=3)
    surface = load_surface(SURFACES / "interior.csv", tuple(spec.parameters))
    regrets = sessions_at(spec, surface, [12, 15], 2)
    best = surface.best({s: (p.lower, p.upper) for s, p in spec.parameters.items()})
    for b in (12, 15):
        alone = OptimizeSpec.model_validate({**spec.model_dump(), "budget": b})
        assert branch_point(alone, b) == b - 3
        for i in range(2):
            rng = np.random.default_rng([1, i])
            state = run_trials(alone, surface, optimize.start(alone), rng, b)
            expected = best - surface.mean(optimize.recommend(state).stimulus)
            assert regrets[b][i] == pytest.approx(expected, abs=1e-12)


def test_a_continued_stored_session_equals_a_full_run_of_the_rule(
    best_spec: OptimizeSpec, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    surface = load_surface(SURFACES / "interior.csv", tuple(best_spec.parameters))
    stored: list[list[dict[str, object]]] = []
    sessions_at(best_spec, surface, [14, 16], 1, stored)  # the shipped rule, 16 trials
    histories = tmp_path / "histories.jsonl"
    row = {"surface": "interior", "variant": "base", "session": 0, "history": stored[0]}
    histories.write_text(json.dumps(row) + "\n", encoding="utf-8")
    rule = 'r3={"replicate_trials": 3}'
    adaptive_continue.main(["--histories", str(histories), "--budgets", "14,16", "--rule", rule])
    line = json.loads(capsys.readouterr().out.strip())
    full = sessions_at(with_options(best_spec, replicate_trials=3), surface, [14, 16], 1)
    assert line["median_14"] == round(full[14][0], 4)
    assert line["median_16"] == round(full[16][0], 4)


def test_a_confidence_gate_replicates_only_once_the_recommendation_is_likely_best(
    best_spec: OptimizeSpec,
) -> None:
    state = _run(best_spec, best_spec.budget - 4)  # the first trial of a 4-trial stage
    probability = optimize.recommend(state).probability_best
    assert 0.0 < probability < 0.99
    shipped = optimize.next_trial(state)
    always = optimize.next_trial(
        optimize.OptimizeState(with_options(best_spec, replicate_trials=4), state.history)
    )
    assert always != shipped

    def gated(level: float) -> dict[str, float]:
        spec = with_options(best_spec, replicate_trials=4, replicate_confidence=level)
        return optimize.next_trial(optimize.OptimizeState(spec, state.history))

    assert gated(0.99) == shipped  # not yet likely best: the acquisition's trial
    assert gated(probability / 2) == always  # likely enough: a top candidate again
    with pytest.raises(ValueError):
        OptimizeOptions(replicate_confidence=1.0)
