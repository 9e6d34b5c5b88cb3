from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from analysis import reliability
from analysis.design import build_layout, set_cell_means
from analysis.ratings import Ratings
from analysis.reliability import inter_rater, intraclass, kendall_w

from .conftest import FACTORS

# Shrout & Fleiss (1979), Table 2: 6 targets rated by 4 judges; published (Table 4)
# ICC(2,1) = .29, ICC(3,1) = .71, ICC(2,4) = .62.
SHROUT_FLEISS = np.array([
    [9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7],
], dtype=float)


def test_icc_reproduces_shrout_fleiss() -> None:
    icc = intraclass(SHROUT_FLEISS)
    assert round(icc.icc2_1, 2) == 0.29
    assert round(icc.icc3_1, 2) == 0.71
    assert round(icc.icc2_k, 2) == 0.62


def test_kendall_w_agrees_with_friedman_statistic() -> None:
    rng = np.random.default_rng(5)
    table = np.round(rng.normal(2, 0.5, size=(9, 4)) * 2) / 2  # ties on purpose
    w, chi2, df, p = kendall_w(table)
    friedman = stats.friedmanchisquare(*table)  # targets as treatments, raters as blocks
    assert chi2 == pytest.approx(friedman.statistic, rel=1e-10)
    assert p == pytest.approx(friedman.pvalue, rel=1e-10)
    assert df == 8
    assert 0.0 <= w <= 1.0


def test_perfect_agreement() -> None:
    column = np.array([1.0, 2.0, 2.5, 3.0])
    table = np.column_stack([column, column, column])
    assert kendall_w(table)[0] == pytest.approx(1.0)
    assert intraclass(table).icc2_1 == pytest.approx(1.0)


def test_test_retest_per_participant(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    results = reliability.test_retest(layout, set_cell_means(paper_like.frame, layout))
    assert [r.participant for r in results] == list(layout.participants)
    frame = paper_like.frame
    p1 = frame[frame["participant"] == "P1"].pivot_table(index=list(FACTORS), columns="set",
                                                         values="rating")
    assert results[0].pearson_r == pytest.approx(stats.pearsonr(p1[1], p1[2])[0], rel=1e-10)
    assert results[0].n_combinations == 27


def test_one_set_only_gives_nan_for_that_participant(stopped_early: Ratings) -> None:
    layout = build_layout(stopped_early.frame, FACTORS)
    retest = reliability.test_retest(layout, set_cell_means(stopped_early.frame, layout))
    results = {r.participant: r for r in retest}
    assert results["P2"].n_combinations == 0
    assert np.isnan(results["P2"].icc2_1)
    assert np.isfinite(results["P3"].icc2_1)


def test_inter_rater_uses_combinations_everyone_rated(stopped_early: Ratings) -> None:
    agreement = inter_rater(build_layout(stopped_early.frame, FACTORS))
    assert agreement.n_raters == 5
    assert agreement.n_combinations == 10  # P5 stopped after 10 trials of set 1
    assert agreement.icc is not None
