"""``censored_ends``: ratings at the scale's ends as censored observations (docs/adaptive.md,
"Session 8, censored ratings"): the imputation against an independent leave-one-out fit, its
effect on the posterior, replay of a persisted state, and the default (off) unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import norm
from sklearn.gaussian_process import GaussianProcessRegressor

from backend.study.adaptive import optimize, surrogate
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from backend.study.adaptive.space import ParameterSpace
from tests.study.adaptive.test_knowledge_gradient import stored_without, with_options
from tests.study.adaptive.test_optimize import _run

NOISE_SD = 0.3


def _ratings_at_the_top(spec: OptimizeSpec, answers: int) -> optimize.OptimizeState:
    """A real session (interior surface) with its best-rated answers set to the scale's top."""
    state = _run(spec, answers)
    ratings = np.array([a.rating for a in state.history])
    top = set(np.argsort(-ratings)[:3].tolist())
    history = tuple(
        optimize.Answer(a.stimulus, spec.scale.max if i in top else a.rating, a.participant)
        for i, a in enumerate(state.history)
    )
    return optimize.OptimizeState(spec, history)


def _one_censored(
    seed: int, axis: int, index: int
) -> tuple[np.random.Generator, np.ndarray, np.ndarray, np.ndarray]:
    """12 stimuli, ratings rising along ``axis`` (rounded to 0.05, below 3.00) but the one at
    ``index``, which is 3.00 (censored), one participant; and the generator, for more draws."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 1.0, (12, 3))
    y = np.round(np.clip(2.4 + 0.5 * u[:, axis] + rng.normal(0, NOISE_SD, 12), 1, 3) / 0.05) * 0.05
    y = np.minimum(y, 2.95)
    y[index] = 3.0
    return rng, u, y, np.zeros(12, dtype=np.int64)


def test_one_round_imputes_the_truncated_leave_one_out_predictive_mean(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _, u, y, who = _one_censored(seed=5, axis=1, index=4)

    def build(ratings: np.ndarray) -> surrogate.Surrogate:
        return surrogate.fit(
            u, ratings, who, signal_sd=0.6, length_scale=0.5, noise_sd=NOISE_SD,
            participant_sd=0.25,
        )  # fmt: skip

    monkeypatch.setattr(surrogate, "CENSORED_ROUNDS", 1)
    imputed = surrogate.censored_ratings(build, u, y, who, (1.0, 3.0, 0.025), NOISE_SD)
    # independently: a GP of the same prior fitted without rating 4 (same prior mean)
    full = build(y)
    rest = np.arange(12) != 4
    X = np.hstack([u, who[:, None].astype(float)])
    loo = GaussianProcessRegressor(full.model.kernel_, alpha=NOISE_SD**2, optimizer=None)
    loo.fit(X[rest], y[rest] - full.prior_mean)
    m, s = loo.predict(X[4:5], return_std=True)
    mu, sd = float(m[0]) + full.prior_mean, float(np.hypot(s[0], NOISE_SD))
    alpha = (3.0 - 0.025 - mu) / sd
    expected = mu + sd * norm.pdf(alpha) / norm.sf(alpha)
    assert imputed[4] == pytest.approx(expected, abs=1e-6)
    assert imputed[4] > 3.0 - 0.025
    assert np.array_equal(imputed[rest], y[rest])  # uncensored ratings are left alone


def test_one_ep_round_fits_the_site_of_the_tilted_leave_one_out_distribution(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng, u, y, who = _one_censored(seed=6, axis=0, index=7)

    def build(ratings: np.ndarray, sites: surrogate.Sites = None) -> surrogate.Surrogate:
        return surrogate.fit(
            u, ratings, who, signal_sd=0.6, length_scale=0.5, noise_sd=NOISE_SD,
            participant_sd=0.25, sites=sites,
        )  # fmt: skip

    monkeypatch.setattr(surrogate, "CENSORED_ROUNDS", 1)
    model = surrogate.censored_fit(build, u, y, who, (1.0, 3.0, 0.025), NOISE_SD)
    # independently: f's cavity at point 7 is its posterior from the other ratings alone
    m0 = float(np.mean(y))
    rest = np.arange(12) != 7
    X = np.hstack([u, who[:, None].astype(float)])
    loo = GaussianProcessRegressor(build(y).model.kernel_, alpha=NOISE_SD**2, optimizer=None)
    loo.fit(X[rest], y[rest] - m0)
    c_mean, c_sd = loo.predict(X[7:8], return_std=True)
    mu, v = float(c_mean[0]) + m0, float(c_sd[0]) ** 2
    # the tilted distribution N(f; mu, v)·Φ((f − 2.975)/σ), its moments by quadrature
    f = np.linspace(mu - 10 * np.sqrt(v), mu + 10 * np.sqrt(v), 200001)
    w = norm.pdf(f, mu, np.sqrt(v)) * norm.cdf((f - 2.975) / NOISE_SD)
    t_mean = float(np.sum(f * w) / np.sum(w))
    t_var = float(np.sum((f - t_mean) ** 2 * w) / np.sum(w))
    precision = 1 / t_var - 1 / v
    site = (t_mean / t_var - mu / v) / precision
    alpha = np.full(12, NOISE_SD**2)
    alpha[7] = 1 / precision
    assert 1 / precision > NOISE_SD**2  # a censored rating says less than an exact one
    expected = build(np.where(rest, y, site), (alpha, m0))
    points = rng.uniform(0.0, 1.0, (50, 3))
    assert np.allclose(model.predict(points)[0], expected.predict(points)[0], atol=1e-5)
    assert np.allclose(model.predict(points)[1], expected.predict(points)[1], atol=1e-5)


@pytest.mark.parametrize("method", ["impute", "ep"])
def test_a_rating_clipped_at_the_top_raises_the_posterior_mean_there(
    best_spec: OptimizeSpec, method: str
) -> None:
    state = _ratings_at_the_top(best_spec, 16)
    spec = with_options(best_spec, censored_ends=True, censored_method=method)
    censored = optimize.OptimizeState(spec, state.history)
    space = ParameterSpace.of(best_spec)
    at_top = np.array(
        [space.to_unit(dict(a.stimulus)) for a in state.history if a.rating == 3.0]
    )
    assert len(at_top) >= 3
    exact, _ = optimize.fit_surrogate(state).predict(at_top)
    latent, _ = optimize.fit_surrogate(censored).predict(at_top)
    assert np.all(latent > exact + 0.01)


@pytest.mark.parametrize("method", ["impute", "ep"])
def test_a_rating_clipped_at_the_bottom_lowers_the_posterior_mean_there(
    best_spec: OptimizeSpec, method: str
) -> None:
    state = _run(best_spec, 12)
    history = (*state.history[:-1], optimize.Answer(state.history[-1].stimulus, 1.0))
    low = optimize.OptimizeState(best_spec, history)
    spec = with_options(best_spec, censored_ends=True, censored_method=method)
    censored = optimize.OptimizeState(spec, history)
    point = ParameterSpace.of(best_spec).to_unit(dict(history[-1].stimulus))[None, :]
    exact, _ = optimize.fit_surrogate(low).predict(point)
    latent, _ = optimize.fit_surrogate(censored).predict(point)
    assert float(latent[0]) < float(exact[0]) - 0.01


@pytest.mark.parametrize("method", ["impute", "ep"])
def test_a_persisted_censored_state_replays_the_same_next_trial_and_recommendation(
    best_spec: OptimizeSpec, method: str
) -> None:
    spec = with_options(best_spec, censored_ends=True, censored_method=method, surrogate="average")
    state = optimize.OptimizeState(spec, _ratings_at_the_top(best_spec, 14).history)
    restored = optimize.OptimizeState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert restored == state
    assert optimize.next_trial(restored) == optimize.next_trial(state)
    assert optimize.recommend(restored) == optimize.recommend(state)
    # and the option changed the search: the same answers without it choose otherwise
    plain = optimize.OptimizeState(with_options(spec, censored_ends=False), state.history)
    assert optimize.recommend(plain).mean < optimize.recommend(state).mean


def test_off_by_default_and_a_state_stored_without_it_replays_as_before(
    best_spec: OptimizeSpec,
) -> None:
    assert OptimizeOptions().censored_ends is False
    assert OptimizeOptions().censored_method == "impute"
    assert best_spec.optimize.censored_ends is False
    state = _ratings_at_the_top(best_spec, 12)
    old = stored_without(state, "censored_ends", "censored_method")
    assert optimize.next_trial(old) == optimize.next_trial(state)
    assert optimize.recommend(old) == optimize.recommend(state)


def test_without_ratings_at_the_ends_the_option_changes_nothing(best_spec: OptimizeSpec) -> None:
    inside = tuple(
        optimize.Answer(a.stimulus, min(max(a.rating, 1.05), 2.95))
        for a in _run(best_spec, 12).history
    )
    state = optimize.OptimizeState(best_spec, inside)
    for method in ("impute", "ep"):
        spec = with_options(best_spec, censored_ends=True, censored_method=method)
        censored = optimize.OptimizeState(spec, state.history)
        assert optimize.next_trial(censored) == optimize.next_trial(state)
        assert optimize.recommend(censored) == optimize.recommend(state)
