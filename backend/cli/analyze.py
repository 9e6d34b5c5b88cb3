"""``crepitus analyze``: the paper's ANOVA and best parameters, extra models, HTML reports.

Each INPUT is a ratings CSV, a data folder or a database; or all INPUTs are answers CSVs
(training mode, recognised by their columns, analysed together as one class: one report in
``--out``); or all are adaptive exports (``*.adaptive.json``, ``crepitus adaptive export``):
recommendations, partial dependence and psychometric fits (:mod:`analysis.adaptive`).
One ratings input writes one report in ``--out``; several write one report per
input under ``--out/inputs/<name>/`` plus the combined report in ``--out`` itself. The
analysis package is imported only when the command runs, so other subcommands start without
loading statsmodels and matplotlib.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from backend.cli import CliError

if TYPE_CHECKING:
    from analysis.ratings import Ratings

NAME = "analyze"
HELP = "Analyse ratings (ANOVA, best parameters, mixed/ordinal models) and write HTML reports."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                        help="ratings CSV, data folder, database or answers CSV "
                        "(several allowed)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="report folder (report.html, summary.json, tables/, figures/)")
    parser.add_argument("--factors", default=None, metavar="T_k,T_smax,J",
                        help="comma-separated factor columns (default: parameters that vary)")
    parser.add_argument("--trace", type=Path, action="append", default=[], metavar="FILE.csv",
                        help="trace CSV (t, phi_dot, torque, phase) to plot; repeatable")
    parser.add_argument("--trial", action="append", default=[], metavar="TRIAL_ID",
                        help="plot this trial's stored telemetry (data folder or database "
                        "inputs); repeatable. Default: up to two rated trials of the best "
                        "combination, when telemetry is stored")
    parser.add_argument("--exclude-degraded", action="store_true",
                        help="leave out trials flagged for a degraded device link (the "
                        "export's 'degraded' column); the report says how many")
    parser.add_argument("--seed", type=int, default=None,
                        help="bootstrap seed (default: a fixed seed, printed in the report)")
    parser.add_argument("--resamples", type=int, default=None,
                        help="bootstrap resamples over participants (default 2000)")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from analysis.adaptive import adaptive_session_ids, grid_ratings, write_adaptive_report
    from analysis.errors import AnalysisInputError
    from analysis.pipeline import DEFAULT_RESAMPLES, DEFAULT_SEED, analyze
    from analysis.ratings import is_store
    from analysis.report import write_report
    from analysis.traces import Trace, load_stored_traces, load_trace

    factors = _factors(args)
    seed = DEFAULT_SEED if args.seed is None else args.seed
    resamples = DEFAULT_RESAMPLES if args.resamples is None else args.resamples
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out} exists and is not a folder")
    training = _training_inputs(args)
    if training:
        return _run_training(training, out)
    if any(path.name.endswith(".adaptive.json") for path in args.inputs):
        return _run_adaptive(args, out)
    try:
        # Adaptive sessions in a data folder get their own report (out/adaptive/); the grid
        # analysis sees only the grid sessions.
        adaptive = [path for path in args.inputs if adaptive_session_ids(path)]
        if adaptive:
            write_adaptive_report(adaptive, out / "adaptive")
            print(out / "adaptive" / "report.html")
        training_sessions = _training_of_stores(args.inputs, out / "training")
        grids = [
            (path, grid_ratings(path, args.exclude_degraded, training_sessions))
            for path in args.inputs
        ]
        inputs = [path for path, ratings in grids if ratings is not None]
        if not inputs:
            return 0
        loaded = [ratings for _, ratings in grids if ratings is not None]
        traces = [load_trace(path) for path in args.trace]
        stores = [path for path in inputs if is_store(path)]
        if args.trial and not stores:
            raise CliError("--trial reads stored telemetry: give a data folder or database "
                           "as INPUT (or plot a trace CSV with --trace)")
        jobs = _jobs(loaded, inputs, out)
        progress = tqdm(jobs, desc="analyze", unit="report", disable=len(jobs) < 2)
        for ratings, folder, title, path in progress:
            progress.set_postfix_str(Path(ratings.source).name)
            analysis = analyze(ratings, factors, seed=seed, n_resamples=resamples)
            shown: list[Trace] = list(traces) if folder == out else []
            if path is not None and is_store(path):
                shown += load_stored_traces(
                    path, args.trial, best_params=analysis.ranking[0].params
                )
            write_report(analysis, folder, shown, title)
    except AnalysisInputError as error:
        raise CliError(str(error)) from None
    except OSError as error:
        raise CliError(f"could not write the report: {error}") from None
    print(out / "report.html")
    return 0


def _factors(args: argparse.Namespace) -> list[str] | None:
    """``--factors`` as a list (None: the design's own)."""
    if args.factors is None:
        return None
    factors = [f.strip() for f in args.factors.split(",") if f.strip()]
    if not factors:
        raise CliError("--factors is empty; give e.g. --factors T_k,T_smax,J")
    return factors


def _jobs(
    loaded: list[Ratings], inputs: list[Path], out: Path
) -> list[tuple[Ratings, Path, str | None, Path | None]]:
    """The reports to write: (ratings, folder, title, input): one for a single input; else one
    per input under ``out/inputs/`` and the combined one in ``out``."""
    from analysis.ratings import combine

    if len(loaded) == 1:
        return [(loaded[0], out, None, inputs[0])]
    jobs: list[tuple[Ratings, Path, str | None, Path | None]] = [
        (ratings, out / "inputs" / folder, None, path)
        for ratings, folder, path in zip(loaded, _folder_names(inputs), inputs, strict=True)
    ]
    jobs.append((combine(loaded, source=f"{len(loaded)} inputs combined"), out,
                 f"Crepitus rating analysis: {len(loaded)} inputs combined", None))  # fmt: skip
    return jobs


def _training_inputs(args: argparse.Namespace) -> list[Path]:
    """The inputs when they are answers CSVs (training mode); [] for ratings inputs."""
    from analysis.training.answers import is_answers_csv

    answers = [path for path in args.inputs if is_answers_csv(path)]
    if answers and len(answers) != len(args.inputs):
        raise CliError("give either answers CSVs (training mode) or ratings inputs, not both")
    if answers and (args.trace or args.trial or args.factors):
        raise CliError("--factors, --trace and --trial apply to ratings, not to answers CSVs")
    return answers


def _training_of_stores(inputs: list[Path], out: Path) -> frozenset[str]:
    """Write the training report (``out``) of the training sessions in data-folder inputs, if
    any; returns their session ids, which the ratings analysis leaves out."""
    from analysis.ratings import is_store
    from analysis.training.answers import load_store_answers
    from analysis.training.report import run_answers

    answers = load_store_answers([path for path in inputs if is_store(path)])
    if answers is None:
        return frozenset()
    run_answers(answers, out)
    print(out / "report.html")
    return frozenset(str(sid) for sid in answers.frame["session_id"])


def _run_training(paths: list[Path], out: Path) -> int:
    from analysis.errors import AnalysisInputError
    from analysis.training.report import run

    try:
        run(paths, out)
    except AnalysisInputError as error:
        raise CliError(str(error)) from None
    except OSError as error:
        raise CliError(f"could not write the report: {error}") from None
    print(out / "report.html")
    return 0


def _run_adaptive(args: argparse.Namespace, out: Path) -> int:
    """Adaptive sessions (``*.adaptive.json``, from ``crepitus adaptive export``)."""
    from analysis.adaptive import is_adaptive_input, write_adaptive_report
    from analysis.errors import AnalysisInputError

    if not all(is_adaptive_input(path) for path in args.inputs):
        raise CliError("give either .adaptive.json exports or ratings inputs, not both")
    if args.trace or args.trial or args.factors or args.exclude_degraded:
        raise CliError("--factors, --trace, --trial and --exclude-degraded apply to ratings, "
                       "not to adaptive exports")
    try:
        write_adaptive_report(args.inputs, out)
    except AnalysisInputError as error:
        raise CliError(str(error)) from None
    except OSError as error:
        raise CliError(f"could not write the report: {error}") from None
    print(out / "report.html")
    return 0


def _folder_names(paths: list[Path]) -> list[str]:
    names: list[str] = []
    for path in paths:
        base = path.stem or path.name or "input"
        name, n = base, 2
        while name in names:
            name, n = f"{base}_{n}", n + 1
        names.append(name)
    return names
