"""Sentences for the report: the paper's style for its ANOVA, one plain line per extra model."""

from __future__ import annotations

import math

from analysis.factorial_anova import AnovaRow

ALPHA = 0.05


def format_p(p: float) -> str:
    """The paper's p style: 1.53E-11, 3.89E-5, .11."""
    if not math.isfinite(p):
        return "n/a"
    if p < 0.001:
        mantissa, exponent = f"{p:.2E}".split("E")
        return f"{mantissa}E{int(exponent)}"
    text = f"{p:.3f}" if p < 0.01 else f"{p:.2f}"
    return text[1:] if text.startswith("0") else text


def format_f(value: float) -> str:
    return f"{value:.3g}" if math.isfinite(value) else "n/a"


def paper_sentence(row: AnovaRow, df_resid: int) -> str:
    """E.g. "T_smax had a significant impact on the ratings (F(2, 108) = 31.6, p = 1.53E-11)"."""
    stat = f"F({row.df}, {df_resid}) = {format_f(row.F)}, p = {format_p(row.p)}"
    kind = "interaction" if ":" in row.term else ""
    name = f"The {row.term} {kind}".replace("  ", " ").strip() if kind else row.term
    if not math.isfinite(row.p):
        return f"{name} could not be tested: no residual degrees of freedom ({stat})."
    if row.p < ALPHA:
        return f"{name} had a significant impact on the ratings ({stat})."
    return f"{name} did not have a statistically significant effect on the rating ({stat})."


def significance(p: float) -> str:
    if not math.isfinite(p):
        return "not testable"
    return "significant" if p < ALPHA else "not significant"
