"""The replication stage of the ``optimize`` chooser (``replicate_trials``, off by default;
docs/adaptive.md, "Session 7"): late in the budget, which near-best stimulus to present again.

The candidates are the current recommendation and the presented stimuli of best posterior mean,
spread at least ``REPLICATE_SPACING`` apart; the trial is the one whose rating has the largest
knowledge gradient over that finite set (a ranking-and-selection rule). Pure functions of the
fitted surrogate and the points (normalized coordinates); thread-safe.
"""

from __future__ import annotations

import numpy as np

from backend.study.adaptive import knowledge_gradient as kg
from backend.study.adaptive import surrogate
from backend.study.adaptive.space import FloatArray

#: The candidates lie at least this far apart (normalized units; a step of the paper's grid is
#: 0.2–0.4): nearer ones are nearly the same stimulus.
REPLICATE_SPACING = 0.1


def top_candidates(
    recommendation: FloatArray,
    presented: FloatArray,
    model: surrogate.Surrogate | surrogate.Averaged,
    who: int,
    limit: int,
) -> FloatArray:
    """``recommendation`` (normalized, snapped), then the ``presented`` stimuli (n × d) in order
    of posterior mean, each kept if it lies at least ``REPLICATE_SPACING`` from every one kept
    before, up to ``limit`` points in all; (≤ limit, d)."""
    kept = [np.asarray(recommendation, dtype=np.float64)]
    mean, _ = model.predict(presented, who)
    for index in np.argsort(-mean, kind="stable"):
        if len(kept) >= limit:
            break
        point = presented[index]
        if min(float(np.linalg.norm(point - other)) for other in kept) >= REPLICATE_SPACING:
            kept.append(point)
    return np.array(kept)


def choose(
    points: FloatArray,
    model: surrogate.Surrogate | surrogate.Averaged,
    who: int,
    noise_sd: float,
) -> FloatArray:
    """The point of ``points`` whose rating has the largest knowledge gradient over them
    (:func:`.knowledge_gradient.set_gain`; ties: the first, the recommendation)."""
    score = kg.set_gain(model, points, who, noise_sd)
    return np.asarray(points[int(np.argmax(score))], dtype=np.float64)
