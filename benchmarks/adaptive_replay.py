"""Replay recommendation rules on stored sessions (issue 14; a development tool).

``benchmarks/adaptive_compare.py --histories FILE`` stores every session's answers. A rule
that changes only the final recommendation (not the choice of trials) can then be compared on
exactly those sessions, at the cost of one recommendation per session and budget: the
trajectories are the shipped chooser's. Each rule is ``adaptive_best.toml`` with some
``[optimize]`` options replaced (``--rule NAME='{"recommend": "lcb"}'``); the surface is
rebuilt from its name as the comparison built it. Prints one JSON line per (rule, surface):
the median regret and the recovered fraction at each budget, and ``presented_B``, the median
over sessions of the smallest regret among the stimuli presented in the first B trials (an
oracle no lab has: how close the trials came, whatever the recommendation).

Run: ``nice -n 19 .venv/bin/python benchmarks/adaptive_replay.py --histories FILE
--rule base='{}' --rule lcb='{"recommend": "lcb"}' [--budgets 20,54]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

from backend.study.adaptive import optimize
from backend.study.adaptive.schema import OptimizeSpec, load_adaptive
from backend.study.adaptive.simulate import _box
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import Surface, load_surface
from benchmarks.adaptive import (
    LIMITS,
    ROOT,
    family_surface,
    paper_cells,
    random_surface,
    write_surface,
)


def surface_named(name: str, spec: OptimizeSpec, folder: Path) -> Surface:
    """The surface a comparison called ``name`` (paper, interior, random_N, family_F_N)."""
    space = ParameterSpace.of(spec)
    if name in ("paper", "interior"):
        return load_surface(ROOT / f"experiments/surfaces/{name}.csv", tuple(spec.parameters))
    path = folder / f"{name}.csv"
    if name.startswith("random_"):
        write_surface(path, space, random_surface(int(name[7:]), space))
    else:
        _, family, index = name.split("_")
        mean = family_surface(int(family), int(index), space.dimension, paper_cells(spec))
        write_surface(path, space, mean)
    return load_surface(path, tuple(spec.parameters))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--histories", action="append", required=True)
    parser.add_argument("--budgets", default="20,54")
    parser.add_argument("--rule", action="append", default=[], help="NAME=JSON options")
    parser.add_argument("--surfaces", default="", help="only these (comma-separated)")
    args = parser.parse_args(argv)
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(best, OptimizeSpec)
    budgets = [int(b) for b in args.budgets.split(",")]
    rules: list[tuple[str, OptimizeSpec]] = []
    for text in args.rule or ["base={}"]:
        name, _, options = text.partition("=")
        merged = {**best.optimize.model_dump(), **json.loads(options or "{}")}
        spec = OptimizeSpec.model_validate({**best.model_dump(), "optimize": merged})
        rules.append((name, OptimizeSpec.model_validate({**spec.model_dump(), "budget": 54})))
    sessions: dict[str, list[list[dict[str, Any]]]] = defaultdict(list)
    for path in args.histories:
        for line in Path(path).read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            sessions[row["surface"]].append(row["history"])
    wanted = set(filter(None, args.surfaces.split(",")))
    with tempfile.TemporaryDirectory() as folder:
        for key, histories in sessions.items():
            if wanted and key not in wanted:
                continue
            surface = surface_named(key, best, Path(folder))
            top = surface.best(_box(best))
            for name, spec in rules:
                line_out: dict[str, object] = {"surface": key, "rule": name}
                for b in budgets:
                    regrets = []
                    for history in histories:
                        state = optimize.OptimizeState.from_dict(
                            {"design": spec.model_dump(mode="json"), "history": history[:b]}
                        )
                        chosen = optimize.recommend(state).stimulus
                        regrets.append(top - surface.mean(chosen))
                    line_out[f"median_{b}"] = round(statistics.median(regrets), 4)
                    closest = [
                        min(top - surface.mean(dict(a["stimulus"])) for a in history[:b])
                        for history in histories
                    ]
                    line_out[f"presented_{b}"] = round(statistics.median(closest), 4)
                    line_out[f"recovered_{b}"] = round(
                        sum(r <= 0.1 + 1e-12 for r in regrets) / len(regrets), 3
                    )
                line_out["sessions"] = len(histories)
                print(json.dumps(line_out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
