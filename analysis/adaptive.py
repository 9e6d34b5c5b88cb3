"""Analysis of adaptive sessions (issue 14, item 6): ``crepitus analyze NAME.adaptive.json``.

Input: the export format of :mod:`backend.study.adaptive.export` (``crepitus adaptive export``
writes it from a data folder; a data folder or database is read through
``backend.store.public.read_adaptive``). Sessions are grouped by experiment and version (one
design each).

- ``optimize``: the recommendation (posterior-mean argmax with its 95 % credible interval) per
  participant, from that participant's own sessions, and for the group, from one surrogate over
  every participant's answers with a per-participant offset (the group mode of
  :mod:`backend.study.adaptive.optimize`); and the group surrogate's partial-dependence plots: for
  each searched parameter, the posterior mean averaged over the other parameters (a Sobol sample
  of the box), with the average posterior SD as a band.
- ``threshold``: per participant, the QUEST+ estimate of the threshold α (95 % credible interval)
  and slope β, the fitted psychometric function with the observed proportion correct per tested
  difference, and the trial history (Δ per trial, correct or not).

Why this imports ``backend.study.adaptive`` (the pure chooser, not the store): the
recommendation and the threshold must be the chooser's own posterior, the one the lab ran, not
a second implementation that could disagree with it. Those modules read no database and no
clock. Writes ``report.html`` (self-contained), ``summary.json`` and ``figures/*.png``.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analysis.errors import AnalysisInputError
from analysis.figures import data_uri, png_bytes
from backend.study.adaptive.export import SUFFIX, AdaptiveRecord, parse_document

#: Points per axis of a partial-dependence curve, and the Sobol sample it averages over.
PD_POINTS = 41
PD_SAMPLE = 256


@dataclass(frozen=True, slots=True)
class Interval:
    """A stimulus (paper symbol → value) with its posterior mean and 95 % interval."""

    stimulus: dict[str, float]
    mean: float
    lower: float
    upper: float
    probability_best: float
    answers: int


def is_adaptive_input(path: Path) -> bool:
    """True for an export document (``*.adaptive.json``)."""
    return path.name.endswith(SUFFIX)


def load_records(path: Path) -> list[AdaptiveRecord]:
    """The adaptive sessions of an export document, or of a data folder or database.

    Raises:
        AnalysisInputError: unreadable, not the format, or no adaptive session in it.
    """
    if is_adaptive_input(path):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise AnalysisInputError(f"{path}: not a readable JSON file ({error})") from None
        from backend.study.errors import DesignError

        try:
            records = parse_document(data, str(path))
        except DesignError as error:
            raise AnalysisInputError(str(error)) from None
    else:
        from backend.store.public import read_adaptive

        try:
            records = read_adaptive(path)
        except OSError as error:
            raise AnalysisInputError(f"{path}: could not read the store ({error})") from None
    if not records:
        raise AnalysisInputError(f"{path}: no adaptive session in it")
    return records


def adaptive_session_ids(path: Path) -> set[str]:
    """The adaptive sessions of a data folder or database (empty for any other input)."""
    from analysis.ratings import is_store

    if is_adaptive_input(path) or not is_store(path):
        return set()
    from backend.store.public import read_adaptive

    try:
        return {r.session_id for r in read_adaptive(path)}
    except OSError:
        return set()  # the grid loader reports the unreadable store


def grid_ratings(path: Path, exclude_degraded: bool, skip: frozenset[str] = frozenset()) -> Any:
    """The ratings of a data folder's *grid* sessions (its adaptive sessions left out: their
    continuous parameters are not factor levels; and the sessions in ``skip``, e.g. training
    sessions, which have answers instead), or None when it has no grid session."""
    import pandas as pd

    from analysis.ratings import is_store, load_ratings, validate_frame
    from backend.store.public import read_ratings

    adaptive = adaptive_session_ids(path) | (skip if is_store(path) else set())
    if not adaptive:
        return load_ratings(path, exclude_degraded)
    rows = [row for row in read_ratings(path) if row["session_id"] not in adaptive]
    if not rows:
        return None
    return validate_frame(pd.DataFrame(rows), source=str(path), exclude_degraded=exclude_degraded)


# ------------------------------------------------------------------------------- optimize


def _interval(best: Any, answers: int) -> Interval:
    return Interval(
        dict(best.stimulus), best.mean, best.lower, best.upper, best.probability_best, answers
    )


def pooled_state(records: Sequence[AdaptiveRecord]) -> Any:
    """One optimize state over every session's answers (each answer keeps its participant);
    the design is the first session's (they share the experiment)."""
    from backend.study.adaptive.optimize import OptimizeState

    states = [OptimizeState.from_dict(r.state) for r in records]
    history = tuple(a for state in states for a in state.history)
    return OptimizeState(states[0].spec, history)


def partial_dependence(state: Any) -> dict[str, dict[str, list[float]]]:
    """Per searched parameter: its grid ``values`` and the posterior ``mean`` and ``sd``
    averaged over a Sobol sample of the other parameters (the group surface)."""
    from scipy.stats import qmc

    from backend.study.adaptive import optimize
    from backend.study.adaptive.space import ParameterSpace

    space = ParameterSpace.of(state.spec)
    model = optimize.fit_surrogate(state)
    sample = qmc.Sobol(space.dimension, scramble=True, seed=state.spec.seed).random(PD_SAMPLE)
    axis = np.linspace(0.0, 1.0, PD_POINTS)
    out: dict[str, dict[str, list[float]]] = {}
    for i, symbol in enumerate(space.symbols):
        means, sds, values = [], [], []
        for position in axis:
            u = sample.copy()
            u[:, i] = position
            mean, sd = model.predict(u)
            means.append(float(np.mean(mean)))
            sds.append(float(np.mean(sd)))
            values.append(space.from_unit(u[0])[symbol])
        out[symbol] = {"values": values, "mean": means, "sd": sds}
    return out


def analyze_optimize(records: Sequence[AdaptiveRecord]) -> dict[str, Any]:
    """Recommendations per participant and for the group, and the partial dependence."""
    from backend.study.adaptive import optimize

    by_participant: dict[str, list[AdaptiveRecord]] = {}
    for record in records:
        by_participant.setdefault(record.participant, []).append(record)
    participants = {}
    for code, own in by_participant.items():
        state = pooled_state(own)
        if state.history:
            participants[code] = _interval(optimize.recommend(state, code), len(state.history))
    group = pooled_state(records)
    if not group.history:
        raise AnalysisInputError(f"experiment {records[0].experiment}: no answers yet")
    return {
        "kind": "optimize",
        "participants": participants,
        "group": _interval(optimize.recommend(group), len(group.history)),
        "partial_dependence": partial_dependence(group),
        "units": {s: _unit(s) for s in group.spec.parameters},
        "scale": [group.spec.scale.min, group.spec.scale.max],
    }


def _unit(symbol: str) -> str:
    from backend.model.params import UNITS

    return UNITS[symbol]


# ------------------------------------------------------------------------------- threshold


def analyze_threshold(records: Sequence[AdaptiveRecord]) -> dict[str, Any]:
    """The QUEST+ estimate per participant (all its sessions' answers together), with the
    trial history."""
    from backend.study.adaptive import threshold

    by_participant: dict[str, list[Any]] = {}
    spec = None
    for record in records:
        state = threshold.ThresholdState.from_dict(record.state)
        spec = state.spec
        by_participant.setdefault(record.participant, []).extend(state.history)
    assert spec is not None
    participants = {}
    for code, history in by_participant.items():
        state = threshold.ThresholdState(spec, tuple(history))
        estimate = threshold.estimate(state)
        participants[code] = {
            "threshold": estimate.threshold,
            "threshold_lower": estimate.threshold_lower,
            "threshold_upper": estimate.threshold_upper,
            "slope": estimate.slope,
            "trials": estimate.trials,
            "history": [
                {
                    "difference": a.difference,
                    "comparison_first": a.comparison_first,
                    "chosen": a.chosen,
                    "correct": a.correct,
                }
                for a in state.history
            ],
        }
    return {
        "kind": "threshold",
        "parameter": spec.threshold.parameter,
        "unit": _unit(spec.threshold.parameter),
        "reference": spec.threshold.reference,
        "lapse_rate": spec.threshold.lapse_rate,
        "participants": participants,
    }


def psychometric(difference: np.ndarray, alpha: float, beta: float, lapse: float) -> np.ndarray:
    """ψ(Δ) = 0.5 + (0.5 − λ)·(1 − exp(−(Δ/α)^β)), the chooser's two-interval Weibull."""
    return np.asarray(0.5 + (0.5 - lapse) * (1.0 - np.exp(-((difference / alpha) ** beta))))


# ------------------------------------------------------------------------------- figures


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _log_axis(ax: Any, which: str) -> None:
    """A log axis labelled with plain numbers at the decades and no crowded minor labels."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    axis = ax.xaxis if which == "x" else ax.yaxis
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(NullFormatter())


def pd_figure(result: dict[str, Any]) -> bytes:
    curves = result["partial_dependence"]
    figure = _figure(3.2 * len(curves), 3.0)
    axes = figure.subplots(1, len(curves), sharey=True, squeeze=False)[0]
    best = result["group"]
    for ax, (symbol, curve) in zip(axes, curves.items(), strict=True):
        values = np.array(curve["values"])
        mean, sd = np.array(curve["mean"]), np.array(curve["sd"])
        ax.fill_between(values, mean - sd, mean + sd, alpha=0.25, color="tab:blue", lw=0)
        ax.plot(values, mean, color="tab:blue")
        ax.axvline(best.stimulus[symbol], color="black", ls="--", lw=1)
        if values[-1] / values[0] > 5:
            _log_axis(ax, "x")
        ax.set_xlabel(f"{symbol} ({result['units'][symbol]})")
    axes[0].set_ylabel("posterior mean rating (± SD)")
    figure.suptitle("Partial dependence of the group surrogate (dashed: recommendation)")
    return png_bytes(figure)


def psychometric_figure(result: dict[str, Any], code: str) -> bytes:
    fit = result["participants"][code]
    history = fit["history"]
    figure = _figure(8.0, 3.0)
    left, right = figure.subplots(1, 2)
    differences = np.array([h["difference"] for h in history])
    correct = np.array([h["correct"] for h in history], dtype=bool)
    grid = np.geomspace(max(differences.min() / 2, 1e-6), differences.max() * 1.2, 200)
    left.plot(grid, psychometric(grid, fit["threshold"], fit["slope"], result["lapse_rate"]))
    for value in np.unique(differences):
        chosen = differences == value
        left.scatter([value], [correct[chosen].mean()], s=12 + 8 * chosen.sum(), color="black")
    left.axvline(fit["threshold"], color="tab:red", ls="--", lw=1)
    left.axvspan(fit["threshold_lower"], fit["threshold_upper"], color="tab:red", alpha=0.1)
    _log_axis(left, "x")
    left.set_ylim(0.4, 1.02)
    left.set_xlabel(f"Δ{result['parameter']} ({result['unit']})")
    left.set_ylabel("proportion correct")
    left.set_title(f"{code}: fit and data (dot size: trials)")
    trials = np.arange(1, len(history) + 1)
    right.plot(trials, differences, color="grey", lw=0.8)
    right.scatter(trials[correct], differences[correct], color="tab:green", s=14, label="correct")
    right.scatter(trials[~correct], differences[~correct], color="tab:red", marker="x", s=18,
                  label="wrong")  # fmt: skip
    _log_axis(right, "y")
    right.set_xlabel("trial")
    right.set_ylabel(f"Δ{result['parameter']} ({result['unit']})")
    right.set_title("trial history")
    right.legend(loc="upper right", fontsize=8)
    return png_bytes(figure)


# ------------------------------------------------------------------------------- report


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def _summary(value: Any) -> Any:
    if isinstance(value, Interval):
        return {
            "stimulus": value.stimulus, "mean": value.mean, "credible_interval":
            [value.lower, value.upper], "probability_best": value.probability_best,
            "answers": value.answers,
        }  # fmt: skip
    if isinstance(value, dict):
        return {k: _summary(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_summary(v) for v in value]
    return value


def _history_table(result: dict[str, Any], code: str, history: list[dict[str, Any]]) -> str:
    """A participant's trial history: per trial, both stimuli's parameter value in the order
    presented, the answer and whether it named the comparison."""
    parameter, unit, reference = result["parameter"], result["unit"], result["reference"]
    rows = [
        f"<h3>Trial history of {html.escape(code)}</h3><table><tr><th>trial</th>"
        f"<th>Δ{parameter} ({unit})</th><th>first {parameter}</th><th>second {parameter}</th>"
        "<th>answer</th><th>correct</th></tr>"
    ]
    for number, trial in enumerate(history, start=1):
        comparison = reference + trial["difference"]
        first, second = (
            (comparison, reference) if trial["comparison_first"] else (reference, comparison)
        )
        rows.append(
            f"<tr><td>{number}</td><td>{trial['difference']:.4g}</td><td>{first:.4g}</td>"
            f"<td>{second:.4g}</td><td>{trial['chosen']}</td>"
            f"<td>{'yes' if trial['correct'] else 'no'}</td></tr>"
        )
    return "".join(rows) + "</table>"


def _stimulus(stimulus: dict[str, float]) -> str:
    return ", ".join(f"{s} = {v:.4g}" for s, v in stimulus.items())


def analyze_records(records: Sequence[AdaptiveRecord]) -> dict[str, dict[str, Any]]:
    """The result per experiment and version (optimize or threshold): sessions of two versions
    of a design are not pooled (their bounds may differ; the lab's group mode pools by name and
    version too). A name with more than one version is reported as ``name vVERSION``."""
    by_version: dict[tuple[str, str], list[AdaptiveRecord]] = {}
    for record in records:
        version = str(record.state.get("design", {}).get("version", ""))
        by_version.setdefault((record.experiment, version), []).append(record)
    names = [name for name, _ in by_version]
    by_experiment = {
        name if names.count(name) == 1 else f"{name} v{version}": own
        for (name, version), own in by_version.items()
    }
    out = {}
    for name, own in by_experiment.items():
        kinds = {r.kind for r in own}
        if len(kinds) != 1:
            raise AnalysisInputError(f"experiment {name}: sessions of kinds {sorted(kinds)}")
        out[name] = analyze_optimize(own) if kinds == {"optimize"} else analyze_threshold(own)
    return out


def write_adaptive_report(paths: Sequence[Path], out_dir: Path) -> dict[str, Any]:
    """Analyse the inputs' adaptive sessions and write the report folder; returns the summary
    written to ``summary.json``."""
    records = [r for path in paths for r in load_records(path)]
    results = analyze_records(records)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    parts = [f"<h1>Adaptive sessions: {html.escape(', '.join(p.name for p in paths))}</h1>"]
    for name, result in results.items():
        parts.append(f"<h2>{html.escape(name)} ({result['kind']})</h2>")
        figures: dict[str, bytes] = {}
        if result["kind"] == "optimize":
            rows = [("group", result["group"]), *result["participants"].items()]
            parts.append("<table><tr><th>who</th><th>recommendation</th><th>mean</th>"
                         "<th>95 % interval</th><th>P(within tolerance of best)</th>"
                         "<th>answers</th></tr>")  # fmt: skip
            for who, best in rows:
                parts.append(
                    f"<tr><td>{html.escape(who)}</td><td>{html.escape(_stimulus(best.stimulus))}"
                    f"</td><td>{best.mean:.2f}</td><td>[{best.lower:.2f}, {best.upper:.2f}]</td>"
                    f"<td>{best.probability_best:.2f}</td><td>{best.answers}</td></tr>"
                )
            parts.append("</table>")
            figures[f"{_safe(name)}_partial_dependence"] = pd_figure(result)
        else:
            parts.append(f"<table><tr><th>participant</th><th>threshold Δ{result['parameter']} "
                         f"({result['unit']})</th><th>95 % interval</th><th>slope β</th>"
                         "<th>trials</th></tr>")  # fmt: skip
            for code, fit in result["participants"].items():
                parts.append(
                    f"<tr><td>{html.escape(code)}</td><td>{fit['threshold']:.4g}</td>"
                    f"<td>[{fit['threshold_lower']:.4g}, {fit['threshold_upper']:.4g}]</td>"
                    f"<td>{fit['slope']:.2f}</td><td>{fit['trials']}</td></tr>"
                )
                figures[f"{_safe(name)}_psychometric_{_safe(code)}"] = psychometric_figure(
                    result, code
                )
            parts.append("</table>")
            for code, fit in result["participants"].items():
                parts.append(_history_table(result, code, fit["history"]))
        for figure_name, png in figures.items():
            (out_dir / "figures" / f"{figure_name}.png").write_bytes(png)
            parts.append(f'<p><img alt="{html.escape(figure_name)}" src="{data_uri(png)}"></p>')
    summary = {"adaptive": _summary(results)}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    style = "body{font-family:system-ui,sans-serif;margin:2em}td,th{padding:2px 8px}" \
        "table{border-collapse:collapse}tr:nth-child(even){background:#f3f3f3}img{max-width:100%}"
    page = (f"<!doctype html><html lang=en><meta charset=utf-8><title>Adaptive sessions</title>"
            f"<style>{style}</style><body>{''.join(parts)}</body></html>")  # fmt: skip
    (out_dir / "report.html").write_text(page, encoding="utf-8")
    return summary
