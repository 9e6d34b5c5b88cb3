"""Benchmark of the ``optimize`` group mode (issue 14, item 2): does pooling help? Prints JSON.

K simulated participants per group share one true surface f (a shipped surface) and each has
an offset b_p ~ N(0, 0.33²) (the paper's between-participant SD); a rating is f + b_p plus noise
(SD 0.3), rounded to the scale's step and clipped to 1–3, as ``crepitus adaptive simulate``'s
rater. Each participant gives 20 trials of ``experiments/adaptive_best_group.toml``,
twice, with the same offsets:

* **pooled** (group mode, as the lab runs it): the participants take turns on the dummy, each
  next trial chosen from the pool of every answer so far with the participant's offset
  (:mod:`backend.study.adaptive.group`); the group recommendation is the group surface's
  posterior-mean argmax after all K × 20 answers, each participant's with their offset;
* **unpooled**: each participant alone (the individual mode), 20 trials, their own
  recommendation.

The regret of a recommended stimulus is f's best over the box minus f there (an offset shifts
the whole surface, so every participant's true best is f's). Reported per surface: the median
regret of the pooled group recommendation (one per group), of the pooled participants'
recommendations, and of the unpooled participants' (one per participant), the fraction within
0.1 (``recovered``), and the ratio pooled group / unpooled, all measured in the same run.

Run: ``.venv/bin/python benchmarks/adaptive_group.py [--groups 10] [--participants 4]
[--trials 20]`` (the default takes a few minutes on two cores).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from backend.study.adaptive import group, optimize
from backend.study.adaptive.schema import DeviceLimits, OptimizeSpec, load_adaptive
from backend.study.adaptive.simulate import rater
from backend.study.adaptive.surface import Surface, load_surface

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "experiments" / "adaptive_best_group.toml"
SURFACES = ("paper.csv", "interior.csv")
LIMITS = DeviceLimits(torque_limit=2.8, period=0.001, damping=0.3)
NOISE_SD = 0.3
#: The paper's between-participant SD (rating points).
PARTICIPANT_SD = 0.33
REGRET_TOLERANCE = 0.1


def _box(spec: OptimizeSpec) -> dict[str, tuple[float, ...]]:
    return {s: (p.lower, p.upper) for s, p in spec.parameters.items()}


def run_group(
    spec: OptimizeSpec, surface: Surface, participants: int, seed: int
) -> dict[str, Any]:
    """One group, pooled and unpooled: the recommendations' true means of f."""
    rng = np.random.default_rng([seed, 0])
    offsets = rng.normal(0.0, PARTICIPANT_SD, participants)
    codes = [f"P{k + 1:02d}" for k in range(participants)]
    rate = rater(spec, NOISE_SD)

    def rating(stimulus: dict[str, float], k: int, noise: np.random.Generator) -> float:
        return rate(surface.mean(stimulus) + float(offsets[k]), noise)

    # pooled: the participants take turns, each choice from the pool so far
    noise = np.random.default_rng([seed, 1])
    pool = optimize.start(spec)
    own = [0] * participants
    for _ in range(spec.budget):
        for k, code in enumerate(codes):
            stimulus = group.next_trial(pool, own[k], code)
            answer = optimize.Answer(stimulus, rating(stimulus, k, noise), code)
            pool = optimize.update(pool, answer)
            own[k] += 1
    pooled_group = optimize.recommend(pool)
    pooled_each = [optimize.recommend(pool, code) for code in codes]
    # unpooled: each participant alone, the same offsets
    alone = []
    for k, code in enumerate(codes):
        noise = np.random.default_rng([seed, 2, k])
        state = optimize.start(spec)
        for _ in range(spec.budget):
            stimulus = optimize.next_trial(state, code)
            answer = optimize.Answer(stimulus, rating(stimulus, k, noise), code)
            state = optimize.update(state, answer)
        alone.append(optimize.recommend(state, code))
    return {
        "offsets": [float(b) for b in offsets],
        "pooled_group": surface.mean(pooled_group.stimulus),
        "pooled_participants": [surface.mean(r.stimulus) for r in pooled_each],
        "unpooled_participants": [surface.mean(r.stimulus) for r in alone],
        "pooled_group_recommendation": pooled_group.stimulus,
    }


def summary(regrets: list[float]) -> dict[str, float]:
    return {
        "median_regret": statistics.median(regrets),
        "recovered": sum(r <= REGRET_TOLERANCE + 1e-12 for r in regrets) / len(regrets),
    }


def bench_surface(
    spec: OptimizeSpec, name: str, groups: int, participants: int, seed: int
) -> dict[str, Any]:
    surface = load_surface(ROOT / "experiments" / "surfaces" / name, tuple(spec.parameters))
    best = surface.best(_box(spec))
    runs = [run_group(spec, surface, participants, seed + g) for g in range(groups)]
    pooled_group = [best - r["pooled_group"] for r in runs]
    pooled_each = [best - m for r in runs for m in r["pooled_participants"]]
    unpooled = [best - m for r in runs for m in r["unpooled_participants"]]
    base = statistics.median(unpooled)
    out: dict[str, Any] = {
        "true_best": best,
        "pooled_group": summary(pooled_group),
        "pooled_participants": summary(pooled_each),
        "unpooled_participants": summary(unpooled),
        "per_group": [
            {"offsets": r["offsets"], "pooled_group_regret": best - r["pooled_group"],
             "unpooled_regrets": [best - m for m in r["unpooled_participants"]]}
            for r in runs
        ],
    }  # fmt: skip
    out["pooled_group_over_unpooled"] = statistics.median(pooled_group) / base if base else None
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--groups", type=int, default=10, help="simulated groups per surface")
    parser.add_argument("--participants", type=int, default=4, help="K participants per group")
    parser.add_argument("--trials", type=int, default=20, help="trials per participant")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--surrogate", choices=("design", "matern", "additive", "average"), default="design",
        help="the design's surrogate (default) or another, to compare on the same groups",
    )
    args = parser.parse_args(argv)
    if args.groups < 1 or args.participants < 2 or args.trials < 2:
        parser.error("--groups ≥ 1, --participants ≥ 2 and --trials ≥ 2 are needed")
    spec = load_adaptive(DESIGN, LIMITS)
    assert isinstance(spec, OptimizeSpec)
    spec = spec.model_copy(update={"budget": args.trials})
    if args.surrogate != "design":
        options = spec.optimize.model_copy(update={"surrogate": args.surrogate})
        spec = spec.model_copy(update={"optimize": options})
    started = time.perf_counter()
    result = {
        "design": str(DESIGN.relative_to(ROOT)),
        "surrogate": spec.optimize.surrogate,
        "groups": args.groups,
        "participants_per_group": args.participants,
        "trials_per_participant": args.trials,
        "noise_sd": NOISE_SD,
        "participant_sd": PARTICIPANT_SD,
        "surfaces": {
            name: bench_surface(spec, name, args.groups, args.participants, args.seed)
            for name in SURFACES
        },
    }
    result["seconds"] = time.perf_counter() - started
    json.dump(result, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
