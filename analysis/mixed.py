"""Linear mixed model: full-factorial fixed effects, a random intercept per participant.

Fitted to the individual ratings (both sets) with statsmodels ``MixedLM`` by REML. Unlike the
paper's ANOVA it uses every rating, accepts unbalanced data as is, and separates the
between-participant spread (the random intercept) from trial noise. Each term is tested with
a Wald χ² on its sum-coded coefficients.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from analysis.coding import effect_design, observation_codes, wald_chi2
from analysis.design import Layout
from analysis.factorial_anova import all_terms, term_name


@dataclass(frozen=True)
class WaldRow:
    term: str
    chi2: float
    df: int
    p: float


@dataclass(frozen=True)
class MixedModel:
    rows: tuple[WaldRow, ...]
    participant_variance: float
    residual_variance: float
    n_obs: int
    n_groups: int
    converged: bool
    warnings: tuple[str, ...]
    skipped_reason: str | None = None

    @property
    def intraclass(self) -> float:
        """Share of rating variance due to stable participant differences."""
        total = self.participant_variance + self.residual_variance
        return self.participant_variance / total if total > 0 else float("nan")


def mixed_model(frame: pd.DataFrame, layout: Layout) -> MixedModel:
    n_groups = frame["participant"].nunique()
    if n_groups < 2:
        return MixedModel((), float("nan"), float("nan"), len(frame), n_groups, False, (),
                          "needs at least two participants")
    if float(np.ptp(frame["rating"].to_numpy(dtype=np.float64))) == 0.0:
        return MixedModel((), float("nan"), float("nan"), len(frame), n_groups, False, (),
                          "every rating is the same value, so there is no variance to model")
    codes = observation_codes([frame[f].to_numpy() for f in layout.factors], layout.levels)
    terms = all_terms(len(layout.factors))
    design, slices = effect_design(codes, layout.n_levels, terms)
    exog = np.column_stack([np.ones(len(frame)), design])
    if np.linalg.matrix_rank(exog) < exog.shape[1]:
        # empty combinations: keep the terms that remain estimable (main effects first)
        terms = [t for t in terms if len(t) == 1]
        design, slices = effect_design(codes, layout.n_levels, terms)
        exog = np.column_stack([np.ones(len(frame)), design])
    from statsmodels.regression.mixed_linear_model import MixedLM

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = MixedLM(frame["rating"].to_numpy(dtype=np.float64), exog,
                            groups=frame["participant"].to_numpy())
            result = model.fit(reml=True)
            coef = np.asarray(result.fe_params)
            cov = np.asarray(result.cov_params())[: exog.shape[1], : exog.shape[1]]
            rows = []
            for term, columns in zip(terms, slices, strict=True):
                shifted = slice(columns.start + 1, columns.stop + 1)
                chi2 = wald_chi2(coef[shifted], cov[shifted, shifted])
                df = columns.stop - columns.start
                rows.append(WaldRow(term_name(term, layout.factors), chi2, df,
                                    float(stats.chi2.sf(chi2, df))))
        except (ValueError, np.linalg.LinAlgError) as error:
            return MixedModel((), float("nan"), float("nan"), len(frame), n_groups, False, (),
                              f"the mixed model could not be fitted ({error})")
    messages = tuple(dict.fromkeys(str(w.message).splitlines()[0].rstrip(".") for w in caught))
    return MixedModel(
        tuple(rows),
        float(np.asarray(result.cov_re).reshape(-1)[0]),
        float(result.scale),
        len(frame),
        n_groups,
        bool(result.converged),
        messages,
    )
