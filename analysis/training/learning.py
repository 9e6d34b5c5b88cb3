"""Learning across sessions: per-trainee accuracy by session, and a logistic mixed model.

Only trainees' scored answers count (modes ``practice`` and ``exam``; grading clinicians are
not learning). The model is logit P(correct) = β₀ + β₁·(session_index − 1) + u_trainee with
u_trainee ~ N(0, σ²): a random intercept per trainee, fitted by statsmodels
``BinomialBayesMixedGLM`` (variational Bayes, ``fit_vb``; the default vague priors). β₀ is the
log-odds of a correct answer in the first session, β₁ the change per session; the report gives
the posterior means and SDs, the odds ratio per session and σ. Fitting warnings (e.g. "VB
fitting did not converge") are kept for the report rather than raised. When the model cannot
be fitted (no variation in correctness, a single session index, a single trainee) it says why
instead.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import sparse, stats

from analysis.training.answers import TRAINEE_MODES, Answers

METHOD = ("statsmodels BinomialBayesMixedGLM (logit link, random intercept per trainee), "
          "variational Bayes fit_vb")


@dataclass(frozen=True)
class CurvePoint:
    participant: str
    session_index: int
    n: int
    correct: int
    rate: float


@dataclass(frozen=True)
class LearningModel:
    """Posterior means (and SDs) of the fixed effects; σ of the trainee intercepts."""

    method: str
    n_obs: int
    n_trainees: int
    n_sessions: int
    intercept: float
    intercept_sd: float
    slope_per_session: float
    slope_sd: float
    odds_ratio_per_session: float
    p_slope_positive: float
    trainee_sd: float
    warnings: tuple[str, ...] = ()
    skipped_reason: str | None = None


@dataclass(frozen=True)
class Learning:
    curve: tuple[CurvePoint, ...]
    model: LearningModel


def trainee_answers(answers: Answers) -> pd.DataFrame:
    """Scored answers of trainees (practice and exam)."""
    scored = answers.scored
    return scored[scored["mode"].isin(TRAINEE_MODES)]


def learning_curve(rows: pd.DataFrame) -> tuple[CurvePoint, ...]:
    grouped = rows.groupby(["participant", "session_index"], sort=True)["correct"].agg(
        ["size", "sum"])
    return tuple(
        CurvePoint(str(participant), int(session), int(n), int(correct), int(correct) / int(n))
        for (participant, session), n, correct in zip(
            grouped.index, grouped["size"], grouped["sum"], strict=True)
    )


def learning_model(rows: pd.DataFrame) -> LearningModel:
    n_obs = len(rows)
    trainees = rows["participant"].nunique()
    sessions = rows["session_index"].nunique()
    reason = None
    if n_obs == 0:
        reason = "no scored practice or exam answers"
    elif rows["correct"].nunique() < 2:
        every = "correct" if float(rows["correct"].iloc[0]) == 1.0 else "wrong"
        reason = f"every scored answer is {every}, so there is no variation to model"
    elif sessions < 2:
        reason = "needs answers from at least two session indices"
    elif trainees < 2:
        reason = "needs at least two trainees for the trainee random effect"
    if reason:
        return _skipped(n_obs, trainees, sessions, reason)
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    codes, _ = pd.factorize(rows["participant"])
    exog_vc = sparse.csr_matrix((np.ones(n_obs), (np.arange(n_obs), codes)),
                                shape=(n_obs, trainees))
    exog = np.column_stack([np.ones(n_obs), rows["session_index"].to_numpy(np.float64) - 1.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = BinomialBayesMixedGLM(rows["correct"].to_numpy(np.float64), exog, exog_vc,
                                          np.zeros(trainees, dtype=np.int64),
                                          fep_names=["intercept", "session"],
                                          vcp_names=["trainee"])
            result = model.fit_vb()
        except (ValueError, np.linalg.LinAlgError) as error:
            return _skipped(n_obs, trainees, sessions,
                            f"the mixed model could not be fitted ({error})")
    mean = np.asarray(result.fe_mean, dtype=np.float64)
    sd = np.asarray(result.fe_sd, dtype=np.float64)
    if not (np.isfinite(mean).all() and np.isfinite(sd).all()):
        return _skipped(n_obs, trainees, sessions, "the mixed model fit did not converge")
    slope, slope_sd = float(mean[1]), float(sd[1])
    messages = tuple(dict.fromkeys(str(w.message).splitlines()[0].rstrip(".") for w in caught))
    return LearningModel(
        METHOD, n_obs, trainees, sessions, float(mean[0]), float(sd[0]), slope, slope_sd,
        math.exp(slope), float(stats.norm.cdf(slope / slope_sd)) if slope_sd > 0 else math.nan,
        float(np.exp(np.asarray(result.vcp_mean, dtype=np.float64)[0])), messages,
    )


def _skipped(n_obs: int, trainees: int, sessions: int, reason: str) -> LearningModel:
    nan = float("nan")
    return LearningModel(METHOD, n_obs, trainees, sessions, nan, nan, nan, nan, nan, nan, nan,
                         (), reason)


def learning(answers: Answers) -> Learning:
    rows = trainee_answers(answers)
    return Learning(learning_curve(rows), learning_model(rows))
