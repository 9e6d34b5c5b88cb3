from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
import statsmodels.formula.api as smf

from analysis.coding import observation_codes
from analysis.design import build_layout
from analysis.factorial_anova import AnovaTable, factorial_anova
from analysis.ratings import Ratings

from .conftest import FACTORS

DATA = Path(__file__).parent / "data"


def _anova_of_cells(ratings: Ratings) -> tuple[AnovaTable, pd.DataFrame]:
    layout = build_layout(ratings.frame, FACTORS)
    cells = layout.cell_frame()
    codes = observation_codes([cells[f].to_numpy() for f in FACTORS], layout.levels)
    return factorial_anova(cells["rating"].to_numpy(), codes, layout.n_levels, FACTORS), cells


def _statsmodels_table(cells: pd.DataFrame, typ: int) -> pd.DataFrame:
    model = smf.ols("rating ~ C(T_k) * C(T_smax) * C(J)", data=cells).fit()
    table: pd.DataFrame = sm.stats.anova_lm(model, typ=typ)
    return table.rename(index=lambda name: name.replace("C(", "").replace(")", ""))


def _assert_matches(table: AnovaTable, reference: pd.DataFrame) -> None:
    for row in table.rows:
        ref = reference.loc[row.term]
        assert row.sum_sq == pytest.approx(ref["sum_sq"], rel=1e-9, abs=1e-12)
        assert row.df == ref["df"]
        assert pytest.approx(ref["F"], rel=1e-9) == row.F
        assert row.p == pytest.approx(ref["PR(>F)"], rel=1e-9, abs=1e-300)
    assert table.residual_sum_sq == pytest.approx(reference.loc["Residual", "sum_sq"], rel=1e-9)
    assert table.df_resid == reference.loc["Residual", "df"]


def test_paper_model_has_108_residual_df_and_matches_statsmodels(paper_like: Ratings) -> None:
    table, cells = _anova_of_cells(paper_like)
    assert len(cells) == 135
    assert table.df_resid == 108
    assert [r.term for r in table.rows] == [
        "T_k", "T_smax", "J", "T_k:T_smax", "T_k:J", "T_smax:J", "T_k:T_smax:J"
    ]
    _assert_matches(table, _statsmodels_table(cells, typ=2))
    _assert_matches(table, _statsmodels_table(cells, typ=1))  # balanced: types coincide
    assert table.ss_type.startswith("balanced")


def test_partial_eta_squared_definition(paper_like: Ratings) -> None:
    table, _ = _anova_of_cells(paper_like)
    for row in table.rows:
        expected = row.sum_sq / (row.sum_sq + table.residual_sum_sq)
        assert row.partial_eta_sq == pytest.approx(expected, rel=1e-12)


def test_unbalanced_cells_match_statsmodels_type_ii(stopped_early: Ratings) -> None:
    table, cells = _anova_of_cells(stopped_early)
    assert len(cells) < 135
    assert table.ss_type == "Type II"
    _assert_matches(table, _statsmodels_table(cells, typ=2))


def test_empty_combination_reduces_df_instead_of_failing(paper_like: Ratings) -> None:
    frame = paper_like.frame
    keep = ~((frame["T_k"] == 0.25) & (frame["T_smax"] == 0.8) & (frame["J"] == 0.03))
    ratings = Ratings(frame[keep].reset_index(drop=True), "x", len(frame))
    table, cells = _anova_of_cells(ratings)
    assert len(cells) == 130
    assert table.row("T_k:T_smax:J").df == 7  # one of the 8 three-way contrasts is lost
    assert table.df_resid == 130 - 26
    assert all(np.isfinite(r.F) for r in table.rows)


def test_textbook_battery_experiment_reproduces_published_anova() -> None:
    """Montgomery (2013), Example 5.1 / Table 5.5: F = 7.91, 28.97, 3.56 on (2, 4; 27) df."""
    data = pd.read_csv(DATA / "montgomery_battery_life.csv", comment="#")
    levels = [sorted(data[c].unique().tolist()) for c in ("material", "temperature")]
    codes = observation_codes([data["material"].to_numpy(), data["temperature"].to_numpy()],
                              levels)
    table = factorial_anova(data["life"].to_numpy(dtype=float), codes, [3, 3],
                            ["material", "temperature"])
    published = {"material": (10683.72, 2, 7.91), "temperature": (39118.72, 2, 28.97),
                 "material:temperature": (9613.78, 4, 3.56)}
    for term, (ss, df, f_value) in published.items():
        row = table.row(term)
        assert row.sum_sq == pytest.approx(ss, abs=0.006)
        assert row.df == df
        assert round(row.F, 2) == f_value
    assert table.residual_sum_sq == pytest.approx(18230.75, abs=0.006)
    assert table.df_resid == 27


def test_no_residual_df_gives_nan_not_an_error(paper_like: Ratings) -> None:
    one = Ratings(paper_like.frame[paper_like.frame["participant"] == "P1"], "x", 54)
    table, _ = _anova_of_cells(one)
    assert table.df_resid == 0
    assert all(np.isnan(r.F) and np.isnan(r.p) for r in table.rows)
