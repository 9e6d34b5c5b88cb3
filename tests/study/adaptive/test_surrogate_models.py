"""The surrogate's additive-plus-interaction kernel and its Bayesian model average
(``optimize.surrogate = "additive"`` / ``"average"``), and that stored states replay as before."""

from __future__ import annotations

import numpy as np
import pytest

from backend.study.adaptive import knowledge_gradient as kg
from backend.study.adaptive import optimize, surrogate
from backend.study.adaptive.schema import OptimizeOptions, OptimizeSpec
from tests.study.adaptive.test_knowledge_gradient import stored_without, with_options
from tests.study.adaptive.test_optimize import _run


def matern52(a: np.ndarray, b: np.ndarray, length: float) -> np.ndarray:
    """Matérn-5/2 written out: (1 + √5 r/ℓ + 5r²/3ℓ²)·exp(−√5 r/ℓ), r the Euclidean distance."""
    r = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)) / length
    return (1 + np.sqrt(5) * r + 5 * r**2 / 3) * np.exp(-np.sqrt(5) * r)


def with_participants(u: np.ndarray, index: float) -> np.ndarray:
    return np.hstack([u, np.full((len(u), 1), index)])


def test_the_additive_kernel_is_its_full_part_plus_the_mean_of_its_one_dimensional_parts() -> None:
    rng = np.random.default_rng(4)
    a, b = rng.uniform(0, 1, (6, 3)), rng.uniform(0, 1, (5, 3))
    kernel = surrogate.GroupKernel(3, 0.1, 0.4, 0.0, 0.27)
    got = kernel(with_participants(a, -1), with_participants(b, -1))
    one_d = sum(matern52(a[:, [i]], b[:, [i]], 0.4) for i in range(3))
    expected = 0.1 * matern52(a, b, 0.4) + 0.27 / 3 * one_d
    assert got == pytest.approx(expected, abs=1e-12)
    # its diagonal is the variance of the sum, and the same participant adds τ²
    same = surrogate.GroupKernel(3, 0.1, 0.4, 0.05, 0.27)
    x = with_participants(a, 0)
    assert same.diag(x) == pytest.approx(np.diag(same(x)), abs=1e-12)
    assert same.diag(x) == pytest.approx(np.full(6, 0.1 + 0.27 + 0.05))
    # a pure additive kernel does not couple the axes: moving only u_2 changes only one term
    additive = surrogate.GroupKernel(3, 0.0, 0.4, 0.0, 0.3)
    p, q = np.array([[0.2, 0.5, 0.1]]), np.array([[0.9, 0.5, 0.1]])
    k = float(additive(with_participants(p, -1), with_participants(q, -1))[0, 0])
    assert k == pytest.approx(0.1 * (float(matern52(p[:, :1], q[:, :1], 0.4)[0, 0]) + 2.0))


def test_share_zero_is_the_full_kernel_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    u = rng.uniform(0, 1, (15, 3))
    y = 2 + rng.normal(0, 0.4, 15)
    who = np.zeros(15, dtype=np.int64)
    common = {"signal_sd": 0.6, "length_scale": 0.5, "noise_sd": 0.3, "participant_sd": 0.25}
    before = surrogate.fit(u, y, who, **common)
    after = surrogate.fit(u, y, who, additive_share=0.0, **common)
    probe = rng.uniform(0, 1, (40, 3))
    assert np.array_equal(before.predict(probe)[0], after.predict(probe)[0])
    shared = surrogate.fit(u, y, who, additive_share=0.7, **common)
    assert not np.allclose(shared.predict(probe)[0], before.predict(probe)[0])


def log_evidence_by_hand(u: np.ndarray, y: np.ndarray, share: float) -> float:
    """−½ yᵀ(K + σ²I)⁻¹y − ½ log|K + σ²I| − n/2 log 2π, y centred at its mean."""
    s2, length, noise2 = 0.36, 0.5, 0.09
    one_d = sum(matern52(u[:, [i]], u[:, [i]], length) for i in range(u.shape[1]))
    k = s2 * (1 - share) * matern52(u, u, length) + s2 * share / u.shape[1] * one_d
    c = k + noise2 * np.eye(len(u))
    r = y - y.mean()
    _, logdet = np.linalg.slogdet(c)
    return float(-0.5 * r @ np.linalg.solve(c, r) - 0.5 * logdet - len(u) / 2 * np.log(2 * np.pi))


def test_model_average_weights_are_prior_times_evidence() -> None:
    rng = np.random.default_rng(6)
    u = rng.uniform(0, 1, (18, 3))
    y = 2 + 0.5 * np.sin(3 * u[:, 0]) + rng.normal(0, 0.3, 18)
    who = np.zeros(18, dtype=np.int64)
    common = {"signal_sd": 0.6, "length_scale": 0.5, "noise_sd": 0.3, "participant_sd": 0.25}
    members = (surrogate.fit(u, y, who, **common),
               surrogate.fit(u, y, who, additive_share=0.7, **common))  # fmt: skip
    for member, share in zip(members, (0.0, 0.7), strict=True):
        assert member.log_evidence == pytest.approx(log_evidence_by_hand(u, y, share), abs=1e-8)
    mixed = surrogate.average(members, (0.2, 0.8))
    odds = 0.8 / 0.2 * np.exp(members[1].log_evidence - members[0].log_evidence)
    assert mixed.weights[1] == pytest.approx(odds / (1 + odds), rel=1e-9)
    assert sum(mixed.weights) == pytest.approx(1.0)
    # the mixture's moments
    probe = rng.uniform(0, 1, (30, 3))
    (m0, s0), (m1, s1) = members[0].predict(probe), members[1].predict(probe)
    w0, w1 = mixed.weights
    mean, sd = mixed.predict(probe)
    assert mean == pytest.approx(w0 * m0 + w1 * m1)
    assert sd**2 == pytest.approx(w0 * (s0**2 + m0**2) + w1 * (s1**2 + m1**2) - mean**2)


def test_the_evidence_prefers_the_additive_model_on_main_effects_and_the_full_one_on_a_twist() -> (
    None
):
    rng = np.random.default_rng(7)
    u = rng.uniform(0, 1, (40, 3))
    who = np.zeros(40, dtype=np.int64)
    common = {"signal_sd": 0.6, "length_scale": 0.5, "noise_sd": 0.3, "participant_sd": 0.25}
    additive = 2 + 0.6 * np.cos(3 * u[:, 0]) - 0.5 * (u[:, 1] - 0.4) ** 2 * 4 + 0.3 * u[:, 2]
    twist = 2 + 2.4 * (u[:, 0] - 0.5) * (u[:, 1] - 0.5) * 4 * np.cos(3 * u[:, 2])
    weights = {}
    for name, f in (("additive", additive), ("twist", twist)):
        y = f + rng.normal(0, 0.3, 40)
        members = (surrogate.fit(u, y, who, **common),
                   surrogate.fit(u, y, who, additive_share=0.9, **common))  # fmt: skip
        weights[name] = surrogate.average(members, (0.5, 0.5)).weights[1]
    assert weights["additive"] > 0.5 > weights["twist"]


def test_mixture_draws_are_seeded_and_follow_the_weights() -> None:
    rng = np.random.default_rng(8)
    u = rng.uniform(0, 1, (12, 3))
    y = 2 + u[:, 0] + rng.normal(0, 0.3, 12)
    who = np.zeros(12, dtype=np.int64)
    common = {"signal_sd": 0.6, "length_scale": 0.5, "noise_sd": 0.3, "participant_sd": 0.25}
    members = (surrogate.fit(u, y, who, **common),
               surrogate.fit(u, y, who, additive_share=0.7, **common))  # fmt: skip
    mixed = surrogate.average(members, (0.5, 0.5))
    probe = rng.uniform(0, 1, (4, 3))
    draws = mixed.sample(probe, 4000, seed=3)
    assert draws.shape == (4, 4000)
    assert np.array_equal(draws, mixed.sample(probe, 4000, seed=3))
    mean, sd = mixed.predict(probe)
    assert draws.mean(axis=1) == pytest.approx(mean, abs=4 * sd.max() / np.sqrt(4000))
    assert draws.std(axis=1) == pytest.approx(sd, rel=0.1)


def test_a_stored_state_that_names_no_surrogate_replays_as_the_full_kernel(
    best_spec: OptimizeSpec,
) -> None:
    assert OptimizeOptions().surrogate == "matern"  # the default is the behaviour before
    matern = with_options(best_spec, surrogate="matern")
    state = _run(matern, 11)
    old = stored_without(state, "surrogate", "additive_share", "additive_prior")
    assert old.spec.optimize.surrogate == "matern"
    assert optimize.next_trial(old) == optimize.next_trial(state)
    assert optimize.recommend(old) == optimize.recommend(state)


@pytest.mark.parametrize("kind", ["additive", "average"])
def test_every_surrogate_replays_from_its_history_in_the_box(
    best_spec: OptimizeSpec, kind: str
) -> None:
    spec = with_options(best_spec, surrogate=kind)
    state = _run(spec, 11)
    replay = optimize.start(spec)
    for answer in state.history:
        assert optimize.next_trial(replay) == dict(answer.stimulus)
        replay = optimize.update(replay, answer)
    rebuilt = optimize.OptimizeState.from_dict(state.to_dict())
    assert rebuilt.spec.optimize.surrogate == kind
    assert optimize.next_trial(rebuilt) == optimize.next_trial(state)
    rec = optimize.recommend(rebuilt)
    assert rec.lower < rec.mean < rec.upper and 0.0 <= rec.probability_best <= 1.0


def test_the_averaged_knowledge_gradient_is_the_weighted_gain_of_its_members(
    best_spec: OptimizeSpec,
) -> None:
    state = _run(with_options(best_spec, surrogate="average"), 12)
    model = optimize.fit_surrogate(state)
    assert isinstance(model, surrogate.Averaged)
    candidates = np.random.default_rng(2).uniform(0, 1, (500, 3))
    mean, sd = model.predict(candidates)
    score = kg.averaged_knowledge_gradient(model, candidates, mean, sd, -1, 0.3)
    scored = np.isfinite(score)
    assert scored.sum() == kg.KG_SHORTLIST
    assert np.all(score[scored] >= -1e-9) and score[scored].max() > 1e-3
    # a member given all the weight gives that member's own knowledge gradient there
    alone = surrogate.Averaged(model.members, (0.0, 1.0))
    member = model.members[1]
    m1, s1 = member.predict(candidates)
    only = kg.averaged_knowledge_gradient(alone, candidates, mean, sd, -1, 0.3)
    own = kg.knowledge_gradient(member, candidates, m1, s1, -1, 0.3)
    both = np.isfinite(only) & np.isfinite(own)
    assert both.sum() > 50
    assert only[both] == pytest.approx(own[both], abs=1e-12)


def test_group_mode_with_the_average_keeps_each_participants_offset(
    best_spec: OptimizeSpec,
) -> None:
    spec = with_options(best_spec, surrogate="average", participant_sd=0.33)
    state = optimize.start(spec)
    for n in range(12):
        who = ("P1", "P2")[n % 2]
        stimulus = optimize.next_trial(state, who)
        rating = 2.5 if who == "P1" else 1.5  # P1 rates a whole point higher
        state = optimize.update(state, optimize.Answer(stimulus, rating, who))
    p1, p2, grouped = (optimize.recommend(state, "P1"), optimize.recommend(state, "P2"),
                       optimize.recommend(state))  # fmt: skip
    assert p1.mean - p2.mean > 0.3
    assert p2.mean < grouped.mean < p1.mean


def test_average_length_scales_are_checked() -> None:
    from pydantic import ValidationError

    assert OptimizeOptions(average_length_scales=[0.25, 0.5, 1.0]).average_length_scales == [
        0.25, 0.5, 1.0
    ]  # fmt: skip
    with pytest.raises(ValidationError, match=r"average_length_scales\.0"):
        OptimizeOptions(average_length_scales=[0.01, 0.5])
    with pytest.raises(ValidationError, match="repeated values"):
        OptimizeOptions(average_length_scales=[0.5, 0.5])
