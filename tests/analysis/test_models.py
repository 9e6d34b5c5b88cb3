"""Mixed and ordinal models (analysis/mixed.py, analysis/ordinal.py)."""

from __future__ import annotations

import numpy as np

from analysis.design import build_layout
from analysis.mixed import mixed_model
from analysis.ordinal import ordinal_model
from analysis.ratings import Ratings

from .conftest import FACTORS


def test_mixed_model_finds_planted_effects(paper_like: Ratings) -> None:
    result = mixed_model(paper_like.frame, build_layout(paper_like.frame, FACTORS))
    p = {row.term: row.p for row in result.rows}
    assert p["T_smax"] < 1e-6
    assert p["J"] < 0.01
    assert p["T_k:T_smax:J"] > 0.05
    assert result.n_obs == 270
    assert result.n_groups == 5
    assert result.residual_variance > 0


def test_mixed_model_runs_on_unbalanced_data(stopped_early: Ratings) -> None:
    result = mixed_model(stopped_early.frame, build_layout(stopped_early.frame, FACTORS))
    assert result.n_obs == len(stopped_early.frame)
    assert [r.term for r in result.rows][:3] == list(FACTORS)


def test_ordinal_model_direction_matches_planted_effects(paper_like: Ratings) -> None:
    result = ordinal_model(paper_like.frame, build_layout(paper_like.frame, FACTORS))
    p = {row.term: row.p for row in result.rows}
    assert p["T_smax"] < 1e-6
    shifts = result.level_shifts
    assert shifts["T_smax"][2] > shifts["T_smax"][0]  # larger T_smax, higher ratings
    assert shifts["J"][0] > shifts["J"][2]  # smaller J, higher ratings
    for values in shifts.values():
        assert abs(sum(values)) < 1e-9  # sum coding
    assert result.categories == (1.0, 1.5, 2.0, 2.5, 3.0)
    assert np.isfinite([r.chi2 for r in result.rows]).all()
