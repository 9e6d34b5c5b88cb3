from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2_contingency

from backend.study.design import load_design, parse_design
from backend.study.trials import build_trial_list, set_orders

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
PAPER = load_design(EXPERIMENTS / "crepitus_rating.toml")
WIDE = load_design(EXPERIMENTS / "crepitus_wide.toml")


@pytest.mark.parametrize("seed", [0, 1, 7, 2**31 - 1, 2**40 + 3])
def test_each_set_is_a_permutation_of_all_combinations(seed: int) -> None:
    trials = build_trial_list(PAPER, seed)
    assert len(trials) == 54
    for set_number in (1, 2):
        in_set = [t for t in trials if t.set_number == set_number]
        assert sorted(t.combination for t in in_set) == list(range(27))
        assert [t.index_in_set for t in in_set] == list(range(1, 28))
        assert {t.params for t in in_set} == set(PAPER.combinations)
        for trial in in_set:
            assert trial.params == PAPER.combinations[trial.combination]
    assert [t.overall_index for t in trials] == list(range(1, 55))
    assert [t.set_number for t in trials] == [1] * 27 + [2] * 27


def test_same_seed_same_order() -> None:
    assert build_trial_list(PAPER, 1234) == build_trial_list(PAPER, 1234)


def test_different_seeds_differ() -> None:
    orders = {tuple(t.combination for t in build_trial_list(PAPER, seed)) for seed in range(50)}
    assert len(orders) == 50


def test_sets_are_shuffled_independently() -> None:
    trials = build_trial_list(PAPER, 99)
    first = [t.combination for t in trials[:27]]
    second = [t.combination for t in trials[27:]]
    assert first != second


def test_positions_are_uniform_over_many_seeds() -> None:
    """Chi-square on the combination × position table of set 1 over 2 700 fixed seeds."""
    seeds = np.random.default_rng(20261212).integers(0, 2**32, size=2700)
    counts = np.zeros((27, 27), dtype=np.int64)
    for seed in seeds:
        (order,) = set_orders(27, 1, int(seed), False)
        for position, combination in enumerate(order):
            counts[combination, position] += 1
    assert counts.sum(axis=1).tolist() == [2700] * 27
    result = chi2_contingency(counts)
    assert result.dof == 26 * 26
    assert result.pvalue > 0.001
    # A biased shuffle (always the identity) must fail the same test.
    biased = np.eye(27, dtype=np.int64) * 2700 + 1
    assert chi2_contingency(biased).pvalue < 1e-9


def test_forbid_boundary_repeat_never_repeats_across_sets() -> None:
    assert WIDE.spec.protocol.forbid_boundary_repeat
    n = len(WIDE.combinations)
    for seed in range(400):
        trials = build_trial_list(WIDE, seed)
        assert trials[n - 1].combination != trials[n].combination
        assert sorted(t.combination for t in trials[n:]) == list(range(n))


def test_without_the_option_boundary_repeats_do_happen() -> None:
    repeats = sum(
        orders[0][-1] == orders[1][0]
        for orders in (set_orders(4, 2, seed, False) for seed in range(400))
    )
    assert repeats > 0


def test_negative_seed_is_refused() -> None:
    with pytest.raises(ValueError, match="non-negative"):
        set_orders(3, 1, -1, False)


def test_single_combination_design_is_allowed() -> None:
    text = (EXPERIMENTS / "crepitus_rating.toml").read_text()
    text = text.replace("T_k = [0.1, 0.15, 0.25]", "T_k = [0.1]")
    text = text.replace("T_smax = [0.5, 0.65, 0.8]", "T_smax = [0.5]")
    text = text.replace("J = [0.0025, 0.01, 0.03]", "J = [0.01]")
    text = text.replace("forbid_boundary_repeat = false", "forbid_boundary_repeat = true")
    design = parse_design(text, "one.toml")
    trials = build_trial_list(design, 5)
    assert [t.combination for t in trials] == [0, 0]
