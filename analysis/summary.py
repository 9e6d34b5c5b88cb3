"""The machine-readable results: ``summary.json`` and the CSV tables.

Keys relied on by other tools: ``n_participants``, ``n_ratings``, ``factors``, ``anova`` (term,
df, df_resid, F, p, partial_eta_sq), ``best`` (params, mean, sd, participant_means) and
``ranking`` (every combination with data, best first). NaN becomes ``null``.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import pandas as pd

from analysis.pipeline import Analysis


def clean(value: Any) -> Any:
    """JSON-safe copy: NaN/inf → None, tuples → lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def summary(analysis: Analysis) -> dict[str, Any]:
    layout = analysis.layout
    anova = analysis.anova
    best = analysis.ranking[0]
    boot = analysis.bootstrap
    result: dict[str, Any] = {
        "source": analysis.ratings.source,
        "n_participants": len(layout.participants),
        "n_ratings": len(analysis.ratings.frame),
        "n_rows_read": analysis.ratings.n_rows_read,
        "excluded_rows": dict(analysis.ratings.excluded),
        "degraded_trials_excluded": analysis.ratings.degraded_excluded,
        "participants_without_ratings": list(analysis.ratings.participants_without_ratings),
        "factors": list(layout.factors),
        "levels": {f: list(v) for f, v in zip(layout.factors, layout.levels, strict=True)},
        "ss_type": anova.ss_type,
        "n_cells": anova.n_obs,
        "anova": [
            {"term": r.term, "df": r.df, "df_resid": anova.df_resid, "F": r.F, "p": r.p,
             "partial_eta_sq": r.partial_eta_sq, "sum_sq": r.sum_sq, "mean_sq": r.mean_sq}
            for r in anova.rows
        ],
        "anova_residual": {"sum_sq": anova.residual_sum_sq, "df": anova.df_resid},
        "best": {
            "params": best.params, "mean": best.mean, "sd": best.sd,
            "participant_means": best.participant_means,
            "participant_tops": best.participant_tops,
        },
        "ranking": [
            {"params": item.params, "mean": item.mean, "sd": item.sd,
             "n_participants": item.n_participants, "participant_tops": item.participant_tops,
             "p_best": float(boot.p_best[item.combination])}
            for item in analysis.ranking
        ],
        "bootstrap": {
            "seed": boot.seed, "n_resamples": boot.n_resamples,
            "resampled": "participants, with replacement",
            "best_mean_ci95": list(boot.best_mean_ci95),
            "best_p_best": float(boot.p_best[best.combination]),
        },
        "incomplete_cells": [asdict(c) for c in analysis.incomplete_cells],
        "repeated_measures": {
            "method": analysis.repeated.method,
            "n_subjects": analysis.repeated.n_subjects,
            "excluded_participants": list(analysis.repeated.excluded_participants),
            "skipped_reason": analysis.repeated.skipped_reason,
            "rows": [asdict(r) for r in analysis.repeated.rows],
        },
        "mixed_model": {
            **{k: v for k, v in asdict(analysis.mixed).items()},
            "intraclass": analysis.mixed.intraclass,
        },
        "ordinal_model": asdict(analysis.ordinal),
        "test_retest": [asdict(r) for r in analysis.retest],
        "inter_rater": asdict(analysis.agreement),
    }
    cleaned: dict[str, Any] = clean(result)
    return cleaned


def tables(analysis: Analysis) -> dict[str, pd.DataFrame]:
    """Name → table, written as ``tables/<name>.csv``."""
    anova = analysis.anova
    anova_rows = [
        {"term": r.term, "sum_sq": r.sum_sq, "df": r.df, "mean_sq": r.mean_sq, "F": r.F,
         "p": r.p, "partial_eta_sq": r.partial_eta_sq}
        for r in anova.rows
    ]
    anova_rows.append({"term": "Residual", "sum_sq": anova.residual_sum_sq,
                       "df": anova.df_resid,
                       "mean_sq": anova.residual_sum_sq / anova.df_resid
                       if anova.df_resid else float("nan")})
    ranking = pd.DataFrame([
        {"rank": i + 1, **item.params, "mean": item.mean, "sd": item.sd,
         "n_participants": item.n_participants, "participant_tops": item.participant_tops,
         "p_best": float(analysis.bootstrap.p_best[item.combination])}
        for i, item in enumerate(analysis.ranking)
    ])
    cells = analysis.layout.cell_frame()
    return {
        "anova": pd.DataFrame(anova_rows),
        "ranking": ranking,
        "cell_means": cells,
        "repeated_measures": pd.DataFrame([asdict(r) for r in analysis.repeated.rows]),
        "mixed_model": pd.DataFrame([asdict(r) for r in analysis.mixed.rows]),
        "ordinal_model": pd.DataFrame([asdict(r) for r in analysis.ordinal.rows]),
        "test_retest": pd.DataFrame([asdict(r) for r in analysis.retest]),
        "incomplete_cells": pd.DataFrame(
            [{"participant": c.participant, **c.params, "n_ratings": c.n_ratings,
              "expected": c.expected} for c in analysis.incomplete_cells],
            columns=["participant", *analysis.layout.factors, "n_ratings", "expected"],
        ),
    }
