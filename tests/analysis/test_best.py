from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.best import bootstrap_best, rank_combinations
from analysis.design import build_layout
from analysis.ratings import Ratings

from .conftest import FACTORS


def _reference(ratings: Ratings) -> pd.DataFrame:
    """Independent pandas computation: participant means of sets, then mean/SD over them."""
    per_participant = ratings.frame.groupby(["participant", *FACTORS])["rating"].mean()
    stats = per_participant.groupby(list(FACTORS)).agg(["mean", "std", "count"])
    return stats.sort_values("mean", ascending=False)


def test_ranking_matches_groupby(paper_like: Ratings) -> None:
    ranking = rank_combinations(build_layout(paper_like.frame, FACTORS))
    reference = _reference(paper_like)
    assert len(ranking) == 27
    means = [item.mean for item in ranking]
    assert means == sorted(means, reverse=True)
    for item in ranking:
        ref = reference.loc[tuple(item.params[f] for f in FACTORS)]
        assert item.mean == pytest.approx(ref["mean"], abs=1e-12)
        assert item.sd == pytest.approx(ref["std"], abs=1e-12)
        assert item.n_participants == ref["count"]
    best = ranking[0]
    per = paper_like.frame.groupby(["participant", *FACTORS])["rating"].mean()
    key = tuple(best.params[f] for f in FACTORS)
    for participant, value in best.participant_means.items():
        assert value == pytest.approx(per.loc[(participant, *key)])


def test_participant_tops_count_each_participants_own_best(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    ranking = rank_combinations(layout)
    grouped = paper_like.frame.groupby(["participant", *FACTORS])["rating"]
    per = grouped.mean().unstack("participant")
    expected_total = int((per == per.max()).sum().sum())  # ties count for each combination
    assert sum(item.participant_tops for item in ranking) == expected_total
    assert sum(item.participant_tops for item in ranking) >= len(layout.participants)


def test_bootstrap_is_seeded_and_consistent(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    best = rank_combinations(layout)[0]
    first = bootstrap_best(layout, best.combination, seed=3, n_resamples=400)
    again = bootstrap_best(layout, best.combination, seed=3, n_resamples=400)
    other = bootstrap_best(layout, best.combination, seed=4, n_resamples=400)
    assert np.array_equal(first.p_best, again.p_best)
    assert not np.array_equal(first.p_best, other.p_best)
    assert first.p_best.sum() == pytest.approx(1.0)
    low, high = first.best_mean_ci95
    assert low <= best.mean <= high
    assert first.p_best[best.combination] == first.p_best.max()


def test_bootstrap_of_one_dominant_combination_is_certain() -> None:
    rows = []
    for p in ("A", "B", "C"):
        for s in (1, 2):
            for level in (0.1, 0.2, 0.3):
                rows.append({"participant": p, "set": s, "T_k": level, "T_smax": 0.8,
                             "J": 0.01, "k_r": 100.0, "rating": 3.0 if level == 0.2 else 1.0})
    layout = build_layout(pd.DataFrame(rows), ("T_k",))
    ranking = rank_combinations(layout)
    assert ranking[0].params == {"T_k": 0.2}
    result = bootstrap_best(layout, ranking[0].combination, seed=0, n_resamples=100)
    assert result.p_best[ranking[0].combination] == 1.0
    assert result.best_mean_ci95 == (3.0, 3.0)


def test_papers_best_combination_statistics() -> None:
    """Paper 4.3: individual ratings 2.5, 2.2, 3.0, 2.25, 2.75 → mean 2.5 (2.54), SD 0.33."""
    values = {"P1": 2.5, "P2": 2.2, "P3": 3.0, "P4": 2.25, "P5": 2.75}
    rows = []
    for participant, best in values.items():
        for level in (0.0025, 0.01, 0.03):
            rating = best if level == 0.0025 else 1.5
            for set_number in (1, 2):  # both sets equal, so the set mean is the value itself
                rows.append({"participant": participant, "set": set_number, "T_k": 0.1,
                             "T_smax": 0.8, "J": level, "k_r": 100.0, "rating": rating})
    best = rank_combinations(build_layout(pd.DataFrame(rows), ("J",)))[0]
    assert best.params == {"J": 0.0025}
    assert best.mean == pytest.approx(2.54)
    assert round(best.sd, 2) == 0.34  # the paper prints 0.33 (sample SD 0.338)
    assert best.participant_means == values
    assert best.participant_tops == 5
