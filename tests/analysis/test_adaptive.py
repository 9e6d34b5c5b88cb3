"""``analysis.adaptive`` on simulated adaptive data in the export format: psychometric fits per
participant (threshold) and recommendations per participant and for the group (optimize)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from analysis.adaptive import load_records, write_adaptive_report
from analysis.errors import AnalysisInputError
from backend.study.adaptive import optimize, threshold
from backend.study.adaptive.export import AdaptiveRecord, document
from backend.study.adaptive.schema import DeviceLimits, OptimizeSpec, ThresholdSpec, load_adaptive
from backend.study.adaptive.simulate import Observer, rater
from backend.study.adaptive.surface import load_surface

ROOT = Path(__file__).resolve().parents[2]
LIMITS = DeviceLimits(torque_limit=2.8, period=0.001, damping=0.3)
THRESHOLDS = {"P01": 0.03, "P02": 0.06, "P03": 0.12}  # N·m, the simulated observers' α
OFFSETS = {"P01": 0.25, "P02": -0.25}  # rating points: a lenient and a strict rater


def threshold_records() -> list[AdaptiveRecord]:
    spec = load_adaptive(ROOT / "experiments/threshold_t_smax.toml", LIMITS)
    assert isinstance(spec, ThresholdSpec)
    records = []
    for n, (code, alpha) in enumerate(THRESHOLDS.items()):
        observer = Observer(alpha, 3.5)
        rng = np.random.default_rng([5, n])
        state = threshold.start(spec)
        while not threshold.finished(state):
            trial = threshold.next_trial(state)
            correct = rng.random() < observer.p_correct(trial.difference)
            chosen = "first" if correct == trial.comparison_first else "second"
            state = threshold.update(state, trial, chosen)
        records.append(AdaptiveRecord(f"s{n}", code, spec.name, state.to_dict()))
    return records


def optimize_records() -> tuple[list[AdaptiveRecord], OptimizeSpec]:
    spec = load_adaptive(ROOT / "experiments/adaptive_best.toml", LIMITS)
    assert isinstance(spec, OptimizeSpec)
    surface = load_surface(ROOT / "experiments/surfaces/interior.csv", tuple(spec.parameters))
    rate = rater(spec, 0.3)
    records = []
    for n, (code, offset) in enumerate(OFFSETS.items()):
        rng = np.random.default_rng([6, n])
        state = optimize.start(spec.model_copy(update={"seed": n + 1}))
        while not optimize.finished(state):
            stimulus = optimize.next_trial(state, code)
            value = rate(min(3.0, surface.mean(stimulus) + offset), rng)
            state = optimize.update(state, optimize.Answer(stimulus, value, code))
        records.append(AdaptiveRecord(f"s{n}", code, spec.name, state.to_dict()))
    return records, spec


def write(path: Path, records: list[AdaptiveRecord]) -> Path:
    path.write_text(json.dumps(document(records)), encoding="utf-8")
    return path


def test_threshold_fits_recover_each_participants_threshold(tmp_path: Path) -> None:
    export = write(tmp_path / "limen.adaptive.json", threshold_records())
    summary = write_adaptive_report([export], tmp_path / "report")
    fits = summary["adaptive"]["threshold_t_smax"]["participants"]
    assert list(fits) == list(THRESHOLDS)
    for code, alpha in THRESHOLDS.items():
        fit = fits[code]
        assert fit["threshold"] == pytest.approx(alpha, rel=0.35)
        assert fit["threshold_lower"] < fit["threshold"] < fit["threshold_upper"]
        assert fit["trials"] == 40 and len(fit["history"]) == 40
        assert (tmp_path / "report/figures" / f"threshold_t_smax_psychometric_{code}.png").stat(
        ).st_size > 5000
    ordered = [fits[c]["threshold"] for c in THRESHOLDS]
    assert ordered == sorted(ordered)  # the finer observer has the smaller threshold
    page = (tmp_path / "report/report.html").read_text(encoding="utf-8")
    assert all(code in page for code in THRESHOLDS) and "data:image/png;base64," in page


def test_optimize_recommends_per_participant_and_for_the_group(tmp_path: Path) -> None:
    records, spec = optimize_records()
    export = write(tmp_path / "best.adaptive.json", records)
    summary = write_adaptive_report([export], tmp_path / "report")
    result = summary["adaptive"]["adaptive_best"]
    surface = load_surface(ROOT / "experiments/surfaces/interior.csv", tuple(spec.parameters))
    true_best = surface.best({s: (p.lower, p.upper) for s, p in spec.parameters.items()})
    group = result["group"]
    assert group["answers"] == 40
    assert true_best - surface.mean(group["stimulus"]) < 0.3
    low, high = group["credible_interval"]
    assert low < group["mean"] < high
    means = {code: result["participants"][code]["mean"] for code in OFFSETS}
    assert means["P01"] > means["P02"]  # the lenient rater's level is higher
    curve = result["partial_dependence"]["T_smax"]
    peak = curve["values"][int(np.argmax(curve["mean"]))]
    assert peak == pytest.approx(0.72, abs=0.15)  # the interior surface's optimum, 0.72 N·m
    assert (tmp_path / "report/figures/adaptive_best_partial_dependence.png").is_file()


def test_a_file_that_is_not_the_export_format_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.adaptive.json"
    bad.write_text(json.dumps({"format": "something-else"}), encoding="utf-8")
    with pytest.raises(AnalysisInputError, match="not an adaptive export"):
        load_records(bad)
    broken = tmp_path / "broken.adaptive.json"
    records = threshold_records()[:1]
    records[0].state["history"][0]["chosen"] = None
    data = document(records)
    del data["sessions"][0]["state"]["design"]["budget"]
    broken.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(AnalysisInputError, match=r"sessions\[1\]: state does not validate"):
        load_records(broken)


def test_two_versions_of_a_design_are_analysed_apart(tmp_path: Path) -> None:
    """As the lab's group mode, the analysis pools sessions of one name and version only."""
    records, _ = optimize_records()
    older = records[1].state | {"design": records[1].state["design"] | {"version": "0.9"}}
    mixed = [records[0], AdaptiveRecord("s9", "P02", records[1].experiment, older)]
    summary = write_adaptive_report([write(tmp_path / "m.adaptive.json", mixed)], tmp_path / "r")
    version = records[0].state["design"]["version"]
    results = summary["adaptive"]
    assert sorted(results) == sorted([f"adaptive_best v{version}", "adaptive_best v0.9"])
    assert list(results[f"adaptive_best v{version}"]["participants"]) == ["P01"]
    assert list(results["adaptive_best v0.9"]["participants"]) == ["P02"]
