"""Continue stored sessions with other late-stage rules (issue 14; a development tool).

``benchmarks/adaptive_compare.py --histories FILE`` stores every session's answers (shipped
chooser, 54 trials). A rule that changes only a budget's last trials (``replicate_trials``,
``final_trials``) and the recommendation presents, before its ``branch_point``
(``benchmarks.adaptive.branch_point``), exactly the stored session's stimuli with exactly its
ratings. So each session is continued from there: its first ``branch_point`` answers, the
rater's generator (``default_rng([1, i])``, one normal per trial) advanced past them, and the
rule's chooser for the rest. That equals a full run of the rule (``sessions_at``), at the cost
of the last trials alone. Prints one JSON line per (rule, surface): the median regret and the
recovered fraction per budget, the grid's median regret on the same seeds and whether the
targets are met (20: ≤ the grid's; 54: ≤ half of it).

Run: ``nice -n 19 .venv/bin/python benchmarks/adaptive_continue.py --histories FILE
--rule base='{}' --rule rep6='{"replicate_trials": 6}' [--budgets 20,54]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeSpec, load_adaptive
from backend.study.adaptive.simulate import _box
from benchmarks.adaptive import LIMITS, NOISE_SD, ROOT, branch_point, grid_regrets, run_trials
from benchmarks.adaptive_replay import surface_named


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--histories", action="append", required=True)
    parser.add_argument("--budgets", default="20,54")
    parser.add_argument("--rule", action="append", default=[], help="NAME=JSON options")
    parser.add_argument("--surfaces", default="", help="only these (comma-separated)")
    parser.add_argument("--sessions", type=int, default=0, help="only the first N (0: all)")
    args = parser.parse_args(argv)
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(best, OptimizeSpec)
    budgets = [int(b) for b in args.budgets.split(",")]
    rules: list[tuple[str, dict[str, Any]]] = []
    for text in args.rule or ["base={}"]:
        name, _, options = text.partition("=")
        rules.append((name, {**best.optimize.model_dump(), **json.loads(options or "{}")}))
    sessions: dict[str, dict[int, list[dict[str, Any]]]] = defaultdict(dict)
    for path in args.histories:
        for line in Path(path).read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            sessions[row["surface"]][int(row["session"])] = row["history"]
    wanted = set(filter(None, args.surfaces.split(",")))
    with tempfile.TemporaryDirectory() as folder:
        for key, stored in sessions.items():
            if wanted and key not in wanted:
                continue
            indices = sorted(stored)[: args.sessions or None]
            surface = surface_named(key, best, Path(folder))
            top = surface.best(_box(best))
            grid = statistics.median(grid_regrets(best, surface, len(indices)))
            for name, options in rules:
                line_out: dict[str, object] = {"surface": key, "rule": name, "grid": round(grid, 4)}
                for b in budgets:
                    spec = OptimizeSpec.model_validate(
                        {**best.model_dump(), "optimize": options, "budget": b}
                    )
                    point = branch_point(spec, b)
                    regrets = []
                    for i in indices:
                        history = stored[i]
                        assert point <= len(history), f"{key} session {i}: too short"
                        state = optimize.OptimizeState.from_dict(
                            {"design": spec.model_dump(mode="json"), "history": history[:point]}
                        )
                        rng = np.random.default_rng([1, i])
                        for _ in range(point):
                            rng.normal(0.0, NOISE_SD)
                        state = run_trials(spec, surface, state, rng, b)
                        regrets.append(top - surface.mean(optimize.recommend(state).stimulus))
                    median = statistics.median(regrets)
                    line_out[f"median_{b}"] = round(median, 4)
                    line_out[f"recovered_{b}"] = round(
                        sum(r <= 0.1 + 1e-12 for r in regrets) / len(regrets), 3
                    )
                    bound = round(grid, 4) / (2 if b >= 54 else 1)  # as optimize_targets
                    line_out[f"met_{b}"] = round(median, 4) <= bound
                line_out["sessions"] = len(indices)
                print(json.dumps(line_out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
