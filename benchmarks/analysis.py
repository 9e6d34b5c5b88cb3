"""Time to write the full ``crepitus analyze`` report (prints JSON).

Cases: the paper-sized study (5 participants × 27 combinations × 2 sets), a generated
1,000-participant study, and training mode: a generated class of 200 trainees × 20 sessions ×
10 cases (two questions each, 80,000 answers): validation and every statistic, each stage
timed, and the report writing apart. The statsmodels import is timed apart in a fresh
interpreter. The baseline, measured in the same run, is the paper's ANOVA alone through statsmodels
``ols`` + ``anova_lm`` on the same cell means; ``ratio`` = report time / baseline.
Run: ``.venv/bin/python benchmarks/analysis.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

# This file is named like the package it measures; keep its folder off the import path.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

def _import_time_s(module: str) -> float:
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def _times(action: Callable[[], object], repeats: int) -> dict[str, float]:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        samples.append(time.perf_counter() - start)
    return {
        "median_s": statistics.median(samples),
        "p99_s": float(np.percentile(samples, 99)),
        "min_s": min(samples),
        "repeats": repeats,
    }


def _training(repeats: int) -> dict[str, object]:
    """The training class: each stage of the analysis timed, medians over ``repeats`` runs."""
    from analysis.training.accuracy import accuracy
    from analysis.training.answers import validate_answers
    from analysis.training.confusion import confusions
    from analysis.training.consistency import consistencies
    from analysis.training.kappa import weighted_kappas
    from analysis.training.learning import learning
    from analysis.training.pipeline import TrainingAnalysis
    from analysis.training.report import write_training_report
    from analysis.training.synthetic import TrainingStudy, generate_answers

    frame = generate_answers(TrainingStudy(n_trainees=200, n_sessions=20, n_cases=10)).frame
    stages: dict[str, list[float]] = {}
    totals: list[float] = []
    result = None
    for _ in range(repeats):
        start = time.perf_counter()
        answers = validate_answers(frame, "class")
        marks = {"validate_s": time.perf_counter()}
        parts = []
        for name, stage in (("accuracy_s", accuracy), ("confusion_s", confusions),
                            ("weighted_kappa_s", weighted_kappas),
                            ("clinician_consistency_s", consistencies),
                            ("learning_with_mixed_model_s", learning)):
            parts.append(stage(answers))
            marks[name] = time.perf_counter()
        totals.append(time.perf_counter() - start)
        previous = start
        for name, mark in marks.items():
            stages.setdefault(name, []).append(mark - previous)
            previous = mark
        result = TrainingAnalysis(answers, *parts)  # type: ignore[arg-type]
    assert result is not None
    with tempfile.TemporaryDirectory() as folder:
        report = _times(partial(write_training_report, result, Path(folder)), 1)
    return {
        "n_answers": len(frame),
        "n_trainees": 200, "n_sessions": 20, "n_cases": 10,
        "analysis": {"median_s": statistics.median(totals), "min_s": min(totals),
                     "repeats": repeats},
        "stages_median_s": {name: statistics.median(v) for name, v in stages.items()},
        "report_writing_s": report["median_s"],
        "mixed_model": result.learning.model.method,
        "mixed_model_warnings": list(result.learning.model.warnings),
        "slope_per_session": result.learning.model.slope_per_session,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the 5-participant case")
    parser.add_argument("--large-repeats", type=int, default=3, help="repeats of the large case")
    parser.add_argument("--training-repeats", type=int, default=3,
                        help="repeats of the training class (200 × 20 × 10)")
    args = parser.parse_args()

    import_s = {m: _import_time_s(m) for m in ("statsmodels.api", "matplotlib", "pandas")}
    import statsmodels.api as sm
    import statsmodels.formula.api as smf

    from analysis.mixed import mixed_model
    from analysis.ordinal import ordinal_model
    from analysis.pipeline import analyze
    from analysis.ratings import validate_frame
    from analysis.report import write_report
    from analysis.synthetic import SyntheticStudy, generate

    results: dict[str, object] = {"import_s": import_s}
    for label, participants, repeats in (("participants_5", 5, args.repeats),
                                         ("participants_1000", 1000, args.large_repeats)):
        ratings = validate_frame(generate(SyntheticStudy(n_participants=participants)), label)
        cells = analyze(ratings, n_resamples=10).layout.cell_frame()

        def baseline(cells: object = cells) -> object:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = smf.ols("rating ~ C(T_k) * C(T_smax) * C(J)", data=cells).fit()
                return sm.stats.anova_lm(model, typ=2)

        with tempfile.TemporaryDirectory() as folder:
            def report(ratings: object = ratings, folder: str = folder) -> object:
                return write_report(analyze(ratings), Path(folder))  # type: ignore[arg-type]

            report_times = _times(report, repeats)
        base_times = _times(baseline, max(repeats, 3))
        layout = analyze(ratings, n_resamples=10).layout
        frame = ratings.frame
        stages = {
            "mixed_model_s": _times(partial(mixed_model, frame, layout), 1)["median_s"],
            "ordinal_model_s": _times(partial(ordinal_model, frame, layout), 1)["median_s"],
        }
        results[label] = {
            "n_ratings": len(ratings.frame),
            "report": report_times,
            "baseline_statsmodels_anova": base_times,
            "ratio_median": report_times["median_s"] / base_times["median_s"],
            "stages": stages,
        }
    results["training_200x20x10"] = _training(args.training_repeats)
    ratings_s = results["participants_1000"]["report"]["median_s"]  # type: ignore[index]
    results["training_200x20x10"]["ratio_to_ratings_1000_report"] = (  # type: ignore[index]
        results["training_200x20x10"]["analysis"]["median_s"] / ratings_s)  # type: ignore[index]
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
