"""The knowledge-gradient acquisition of the ``optimize`` chooser (Frazier, Powell and Dayanik
2009): the expected gain of the posterior-mean argmax from one more rating at a candidate, for
one GP surrogate or for a model average of them (:mod:`.surrogate`). Pure functions of the
fitted surrogate and the candidates; thread-safe.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from backend.study.adaptive import surrogate
from backend.study.adaptive.space import FloatArray

#: Knowledge gradient: the best-mean points it compares against, and its quadrature over Z.
KG_REFERENCE = 48
KG_SHORTLIST = 384
KG_MIN_WEIGHT = 1e-3
_KG_NODES, _KG_WEIGHTS = np.polynomial.hermite_e.hermegauss(20)
_KG_WEIGHTS = _KG_WEIGHTS / _KG_WEIGHTS.sum()


def _shortlist(mean: FloatArray, sd: FloatArray) -> npt.NDArray[np.intp]:
    """Where KG can be large: the ``KG_SHORTLIST`` candidates of highest mean + 2 SD."""
    return np.argsort(-(mean + 2.0 * sd))[:KG_SHORTLIST]


def knowledge_gradient(
    model: surrogate.Surrogate,
    candidates: FloatArray,
    mean: FloatArray,
    sd: FloatArray,
    who: int,
    noise_sd: float,
) -> FloatArray:
    """KG(x) = E[max over A of the posterior mean after one more rating at x] − max over A of
    the mean now (Frazier, Powell and Dayanik 2009), A the ``KG_REFERENCE`` candidates of best
    mean: the expected gain of the recommendation (a posterior-mean argmax) from rating x,
    which is what the final recommendation needs under noise. The expectation over the
    rating's standard-normal innovation Z is a 20-point Gauss–Hermite sum; the posterior
    covariance of f(x) with f(A) comes from the fitted GP's Cholesky factor (cross terms only).
    Only the ``KG_SHORTLIST`` candidates of highest mean + 2·SD are scored (−∞ elsewhere).
    """
    shortlist = _shortlist(mean, sd)
    score = np.full(len(candidates), -np.inf)
    score[shortlist] = gain_at(model, candidates, shortlist, mean, sd, who, noise_sd)
    return score


def gain_at(
    model: surrogate.Surrogate,
    candidates: FloatArray,
    shortlist: npt.NDArray[np.intp],
    mean: FloatArray,
    sd: FloatArray,
    who: int,
    noise_sd: float,
) -> FloatArray:
    """The knowledge gradient of one GP at ``candidates[shortlist]`` (its own ``mean``, ``sd``
    at every candidate)."""
    reference = np.argsort(-mean)[:KG_REFERENCE]
    cross = model.cross_covariance(candidates[shortlist], candidates[reference], who)
    slope = cross / np.sqrt(sd[shortlist] ** 2 + noise_sd**2)[:, None]  # (shortlist, A)
    level = mean[reference]
    best = level[None, :, None] + slope[:, :, None] * _KG_NODES[None, None, :]
    expected = np.max(best, axis=1) @ _KG_WEIGHTS
    return np.asarray(expected - np.max(level), dtype=np.float64)


def averaged_knowledge_gradient(
    model: surrogate.Averaged,
    candidates: FloatArray,
    mean: FloatArray,
    sd: FloatArray,
    who: int,
    noise_sd: float,
) -> FloatArray:
    """The knowledge gradient under a model average: Σ_m w_m KG_m(x), each member's gain
    given that member were the truth (the weights held fixed), on the shortlist of highest
    mixture mean + 2 SD (−∞ elsewhere). Members of weight below ``KG_MIN_WEIGHT`` are left
    out (their share of the gain is at most that fraction of theirs)."""
    shortlist = _shortlist(mean, sd)
    score = np.full(len(candidates), -np.inf)
    score[shortlist] = _weighted_gain(model, candidates, shortlist, who, noise_sd)
    return score


def _weighted_gain(
    model: surrogate.Averaged, points: FloatArray, chosen: npt.NDArray[np.intp], who: int,
    noise_sd: float,
) -> FloatArray:
    """Σ_m w_m · (member m's gain at ``points[chosen]``, that member being the truth), over
    the members of weight ≥ ``KG_MIN_WEIGHT``."""
    total = np.zeros(len(chosen))
    for member, weight in zip(model.members, model.weights, strict=True):
        if weight < KG_MIN_WEIGHT:
            continue
        mean, sd = member.predict(points, who)
        total += weight * gain_at(member, points, chosen, mean, sd, who, noise_sd)
    return total


def set_gain(
    model: surrogate.Surrogate | surrogate.Averaged,
    points: FloatArray,
    who: int,
    noise_sd: float,
) -> FloatArray:
    """The knowledge gradient over a small finite set: for each of ``points`` (n × d, n ≤
    ``KG_REFERENCE``), the expected gain of the best posterior mean among ``points`` from one
    more rating there (a ranking-and-selection rule: which of a few top stimuli to measure
    again). Under a model average, Σ_m w_m times each member's own gain."""
    every = np.arange(len(points))
    if isinstance(model, surrogate.Surrogate):
        mean, sd = model.predict(points, who)
        return gain_at(model, points, every, mean, sd, who, noise_sd)
    return _weighted_gain(model, points, every, who, noise_sd)
