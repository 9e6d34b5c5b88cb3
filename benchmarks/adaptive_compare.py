"""Compare chooser variants on the same surfaces and sessions (issue 14; a development tool).

Each variant is ``experiments/adaptive_best.toml`` with some ``[optimize]`` options
replaced (``--variant NAME='{"surrogate": "additive"}'``). Every session runs to the largest
budget in ``--budgets``, and each smaller budget branches off it where its own last trials
(``final_trials``, ``replicate_trials``) begin: with ``stop_probability = 1`` (the shipped
design) the trials before do not depend on the budget, so this equals a run with budget n, at a
fraction of the cost (``benchmarks.adaptive.sessions_at``). The simulated rater, its seeds
(``default_rng([1, i])`` for session i) and the grid baseline are those of
``benchmarks/adaptive.py`` and ``crepitus adaptive simulate``, so the numbers are comparable
with its record. Prints one JSON line per (variant, surface) to stdout.

Run: ``nice -n 19 .venv/bin/python benchmarks/adaptive_compare.py --family 1 --surfaces 4,5,6
--sessions 20 --variant base='{}' --variant add='{"surrogate": "additive"}'``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from backend.study.adaptive.schema import OptimizeSpec, load_adaptive
from backend.study.adaptive.space import ParameterSpace
from backend.study.adaptive.surface import load_surface
from benchmarks.adaptive import (
    LIMITS,
    ROOT,
    family_surface,
    grid_regrets,
    paper_cells,
    random_surface,
    sessions_at,
    write_surface,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--family", type=int, default=1)
    parser.add_argument("--surfaces", default="", help="family indices, comma-separated")
    parser.add_argument("--named", default="", help="paper, interior, random_N (comma-separated)")
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--budgets", default="20,54")
    parser.add_argument(
        "--first-session", type=int, default=0,
        help="index of the first session (its seeds); 20 with --sessions 20: sessions 20-39",
    )
    parser.add_argument("--variant", action="append", default=[], help="NAME=JSON options")
    parser.add_argument(
        "--histories", default=None,
        help="write every session's answers here (JSON lines: surface, variant, session, "
        "history), to replay other recommendation rules on the same sessions",
    )
    args = parser.parse_args(argv)
    best = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(best, OptimizeSpec)
    space = ParameterSpace.of(best)
    budgets = [int(b) for b in args.budgets.split(",")]
    variants: list[tuple[str, OptimizeSpec]] = []
    for text in args.variant or ["base={}"]:
        name, _, options = text.partition("=")
        merged = {**best.optimize.model_dump(), **json.loads(options or "{}")}
        variants.append(
            (name, OptimizeSpec.model_validate({**best.model_dump(), "optimize": merged}))
        )
    with tempfile.TemporaryDirectory() as folder:
        surfaces: list[tuple[str, Path]] = []
        for name in filter(None, args.named.split(",")):
            if name.startswith("random_"):
                path = Path(folder) / f"{name}.csv"
                write_surface(path, space, random_surface(int(name[7:]), space))
            else:
                path = ROOT / f"experiments/surfaces/{name}.csv"
            surfaces.append((name, path))
        for index in filter(None, args.surfaces.split(",")):
            key = f"family_{args.family}_{index}"
            path = Path(folder) / f"{key}.csv"
            mean = family_surface(args.family, int(index), space.dimension, paper_cells(best))
            write_surface(path, space, mean)
            surfaces.append((key, path))
        for key, path in surfaces:
            surface = load_surface(path, tuple(best.parameters))
            grid = statistics.median(
                grid_regrets(best, surface, args.sessions, args.first_session)
            )
            for name, spec in variants:
                t0 = time.perf_counter()
                kept: list[list[dict[str, object]]] = []
                regrets = sessions_at(
                    spec, surface, budgets, args.sessions, kept, args.first_session
                )
                if args.histories is not None:
                    with Path(args.histories).open("a", encoding="utf-8") as out:
                        for i, history in enumerate(kept):
                            row = {"surface": key, "variant": name, "session": i}
                            out.write(json.dumps({**row, "history": history}) + "\n")
                line: dict[str, object] = {"surface": key, "variant": name, "grid": round(grid, 4)}
                for b in budgets:
                    line[f"median_{b}"] = round(statistics.median(regrets[b]), 4)
                    line[f"recovered_{b}"] = round(
                        sum(r <= 0.1 + 1e-12 for r in regrets[b]) / args.sessions, 3
                    )
                line["seconds"] = round(time.perf_counter() - t0, 1)
                print(json.dumps(line), flush=True)
                print(key, name, file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
