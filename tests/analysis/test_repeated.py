from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from analysis.design import build_layout
from analysis.ratings import Ratings
from analysis.repeated import anovarm_tests, contrast_tests, repeated_measures

from .conftest import FACTORS


def test_contrast_computation_equals_statsmodels_anovarm(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    ours = contrast_tests(layout.cell_means, layout)
    reference = anovarm_tests(layout.cell_means, list(layout.participants), layout)
    assert set(ours) == set(reference)
    for term, (f_value, df1, df2, p) in reference.items():
        assert ours[term][0] == pytest.approx(f_value, rel=1e-9)
        assert ours[term][1:3] == (df1, df2)
        assert ours[term][3] == pytest.approx(p, rel=1e-9)


def test_degrees_of_freedom_and_sphericity(paper_like: Ratings) -> None:
    result = repeated_measures(build_layout(paper_like.frame, FACTORS))
    assert result.method == "statsmodels AnovaRM"
    rows = {r.term: r for r in result.rows}
    assert (rows["T_smax"].df, rows["T_smax"].df_resid) == (2.0, 8.0)
    assert (rows["T_k:T_smax:J"].df, rows["T_k:T_smax:J"].df_resid) == (8.0, 32.0)
    for row in result.rows:
        assert 1.0 / row.df - 1e-12 <= row.gg_epsilon <= 1.0 + 1e-12
        corrected = stats.f.sf(row.F, row.gg_epsilon * row.df, row.gg_epsilon * row.df_resid)
        assert row.p_gg == pytest.approx(corrected, rel=1e-12)
    for term in ("T_smax", "J"):  # F well above 1: fewer df can only raise p
        assert rows[term].p_gg >= rows[term].p
    assert np.isnan(rows["T_k:T_smax:J"].mauchly_w)  # 8 contrasts, 5 participants: untestable
    assert 0.0 < rows["T_smax"].mauchly_w <= 1.0


def test_incomplete_participant_is_named_not_dropped_silently(stopped_early: Ratings) -> None:
    result = repeated_measures(build_layout(stopped_early.frame, FACTORS))
    assert result.excluded_participants == ("P5",)
    assert result.n_subjects == 4
