"""Ordinal (cumulative-link, logit) model of the ratings (statsmodels ``OrderedModel``).

Ratings are bounded (1–3) and ordered, not interval data. The ratings are grouped to the
nearest half point (1, 1.5, …, 3) as ordered categories, and the main effects are fitted on
every rating (sum-coded, so each coefficient is a level's shift from the average on the
log-odds scale). Each factor is tested with a Wald χ²; interactions are left out because the
full-factorial cumulative model is poorly determined with a handful of raters. Participants
are not modelled as random here; the mixed model covers that.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from analysis.coding import effect_design, observation_codes, wald_chi2
from analysis.design import Layout
from analysis.factorial_anova import term_name
from analysis.mixed import WaldRow


@dataclass(frozen=True)
class OrdinalModel:
    """``level_shifts`` maps factor → per-level log-odds shift (sums to zero; + = higher)."""

    rows: tuple[WaldRow, ...]
    level_shifts: dict[str, list[float]]
    categories: tuple[float, ...]
    n_obs: int
    converged: bool
    warnings: tuple[str, ...]
    skipped_reason: str | None = None


def ordinal_model(frame: pd.DataFrame, layout: Layout) -> OrdinalModel:
    grouped = np.round(frame["rating"].to_numpy(dtype=np.float64) * 2.0) / 2.0
    categories = tuple(float(c) for c in np.unique(grouped))
    if len(categories) < 2:
        return OrdinalModel((), {}, categories, len(frame), False, (),
                            "all ratings fall in one category")
    codes = observation_codes([frame[f].to_numpy() for f in layout.factors], layout.levels)
    terms = [(i,) for i in range(len(layout.factors))]
    design, slices = effect_design(codes, layout.n_levels, terms)
    endog = np.searchsorted(np.asarray(categories), grouped)
    from statsmodels.miscmodels.ordinal_model import OrderedModel

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = OrderedModel(endog, design, distr="logit")
            result = model.fit(method="bfgs", disp=False, maxiter=500)
            coef = np.asarray(result.params)
            cov = np.asarray(result.cov_params())
        except (ValueError, np.linalg.LinAlgError) as error:
            # A singular information matrix: typically a factor level whose ratings all fall
            # in one category (separation), so some shifts are unbounded.
            return OrdinalModel((), {}, categories, len(frame), False, (),
                                f"the ordinal model could not be fitted ({error}); this "
                                "usually means some level's ratings all fall in one category")
    if not np.all(np.isfinite(cov)):
        return OrdinalModel((), {}, categories, len(frame), False, (),
                            "the ordinal model's covariance is not finite (separation: some "
                            "level's ratings all fall in one category)")
    rows = []
    shifts: dict[str, list[float]] = {}
    for term, columns in zip(terms, slices, strict=True):
        beta = coef[columns]
        chi2 = wald_chi2(beta, cov[columns, columns])
        df = columns.stop - columns.start
        rows.append(WaldRow(term_name(term, layout.factors), chi2, df,
                            float(stats.chi2.sf(chi2, df))))
        shifts[layout.factors[term[0]]] = [*beta.tolist(), float(-beta.sum())]
    converged = bool(result.mle_retvals.get("converged", False))
    messages = tuple(dict.fromkeys(str(w.message).splitlines()[0].rstrip(".") for w in caught))
    return OrdinalModel(tuple(rows), shifts, categories, len(frame), converged, messages)
