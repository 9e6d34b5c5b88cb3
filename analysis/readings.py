"""One plain-language line per model, plus the data-quality notes, for the report."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from analysis.mixed import WaldRow
from analysis.pipeline import Analysis
from analysis.wording import format_p

SS_REASON = (
    "Type II sums of squares: each effect is adjusted for all effects that do not contain it. "
    "With unbalanced data this respects marginality and stays defined when a combination has "
    "no data, where Type III is not estimable; in balanced data all types give the same table."
)


def _terms(names: Sequence[str]) -> str:
    return ", ".join(names) if names else "none"


def _split(rows: Sequence[tuple[str, float]]) -> tuple[list[str], list[str]]:
    significant = [t for t, p in rows if math.isfinite(p) and p < 0.05]
    other = [t for t, p in rows if not (math.isfinite(p) and p < 0.05)]
    return significant, other


def repeated_reading(analysis: Analysis) -> str:
    rm = analysis.repeated
    if rm.skipped_reason:
        return f"Not run: {rm.skipped_reason}."
    significant, _ = _split([(r.term, r.p) for r in rm.rows])
    text = (f"Testing each effect against its own variation between the {rm.n_subjects} "
            f"participants, the significant effects are: {_terms(significant)}.")
    if rm.excluded_participants:
        text += (" Left out of this model only (they miss combinations): "
                 f"{', '.join(rm.excluded_participants)}.")
    return text


def sphericity_note(analysis: Analysis) -> str:
    rm = analysis.repeated
    if rm.skipped_reason or not rm.rows:
        return ""
    untestable = [r.term for r in rm.rows if r.df > 1 and not math.isfinite(r.mauchly_p)]
    violated = [r.term for r in rm.rows if math.isfinite(r.mauchly_p) and r.mauchly_p < 0.05]
    text = ("Sphericity (equal variances of all differences between levels) is assumed by the "
            "uncorrected F. Mauchly's test flags a violation for: "
            f"{_terms(violated)}.")
    if untestable:
        text += (f" It cannot be tested for {_terms(untestable)}: these have more contrasts "
                 f"than participants minus one ({rm.n_subjects - 1}).")
    text += (" The Greenhouse–Geisser ε (1 = spherical; its lower bound is 1/df) and the "
             "ε-corrected p are given for every effect; read the corrected p when ε is well "
             "below 1.")
    return text


def wald_reading(rows: Sequence[WaldRow]) -> str:
    significant, _ = _split([(r.term, r.p) for r in rows])
    return _terms(significant)


def mixed_reading(analysis: Analysis) -> str:
    mixed = analysis.mixed
    if mixed.skipped_reason:
        return f"Not run: {mixed.skipped_reason}."
    share = mixed.intraclass
    return (f"Using all {mixed.n_obs} ratings and giving each participant their own baseline "
            f"(SD {math.sqrt(max(mixed.participant_variance, 0.0)):.2f} rating points; "
            f"{100 * share:.0f} % of the variance), the significant terms are: "
            f"{wald_reading(mixed.rows)}.")


def ordinal_reading(analysis: Analysis) -> str:
    ordinal = analysis.ordinal
    if ordinal.skipped_reason:
        return f"Not run: {ordinal.skipped_reason}."
    layout = analysis.layout
    best_factor, best_level, best_shift = "", 0.0, -math.inf
    for factor, shifts in ordinal.level_shifts.items():
        index = int(np.argmax(shifts))
        if shifts[index] > best_shift:
            levels = layout.levels[layout.factors.index(factor)]
            best_factor, best_level, best_shift = factor, levels[index], shifts[index]
    categories = ", ".join(f"{c:g}" for c in ordinal.categories)
    return (f"Treating ratings as ordered categories ({categories}), "
            f"the factors that shift ratings are: {wald_reading(ordinal.rows)}; the strongest "
            f"upward push is {best_factor} = {best_level:g} "
            f"(odds of a higher rating × {math.exp(best_shift):.2f} against the average level).")


def _icc_words(value: float) -> str:
    """Koo & Li (2016): < .5 poor, .5–.75 moderate, .75–.9 good, > .9 excellent."""
    if not math.isfinite(value):
        return "undefined"
    if value < 0.5:
        return "poor"
    if value < 0.75:
        return "moderate"
    return "good" if value < 0.9 else "excellent"


def retest_reading(analysis: Analysis) -> str:
    values = [r.icc2_1 for r in analysis.retest if math.isfinite(r.icc2_1)]
    if not values:
        return "Not computable: needs participants with both set 1 and set 2 ratings."
    median = float(np.median(values))
    return (f"Between set 1 and set 2 the median ICC(2,1) is {median:.2f} "
            f"(range {min(values):.2f}–{max(values):.2f}): {_icc_words(median)} test–retest "
            "reliability (Koo & Li 2016 bands).")


def agreement_reading(analysis: Analysis) -> str:
    agreement = analysis.agreement
    if agreement.icc is None:
        return ("Not computable: needs at least two participants and two combinations that "
                "every participant rated.")
    w = agreement.kendall_w
    words = "strong" if w >= 0.7 else "moderate" if w >= 0.5 else "weak"
    return (f"The participants' mean ratings agree with ICC(2,k) = {agreement.icc.icc2_k:.2f} "
            f"({_icc_words(agreement.icc.icc2_k)}), single rater ICC(2,1) = "
            f"{agreement.icc.icc2_1:.2f}; Kendall's W = {w:.2f} ({words} agreement on the "
            f"ranking, p = {format_p(agreement.p)}).")


def bootstrap_reading(analysis: Analysis) -> str:
    boot = analysis.bootstrap
    best = analysis.ranking[0]
    low, high = boot.best_mean_ci95
    return (f"Resampling participants {boot.n_resamples} times (seed {boot.seed}), the best "
            f"combination comes out on top in {100 * boot.p_best[best.combination]:.0f} % of "
            f"resamples; 95 % interval of its mean rating {low:.2f}–{high:.2f}.")
