"""Write one report folder: ``report.html`` (self-contained), ``tables/*.csv``, ``figures/*.png``
and ``summary.json``."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from analysis import figures, readings
from analysis.pipeline import Analysis
from analysis.summary import summary, tables
from analysis.traces import Trace
from analysis.wording import format_f, format_p, paper_sentence, significance

MAX_LISTED = 40  # longer lists (ranking, incomplete cells) are cut in the HTML, full in CSV

TEMPLATE_FILE = "report_template.html"  # jinja2, autoescaped; beside this module

CAPTIONS = {
    "ratings_map": "Mean rating of every combination (as paper Fig. 8); red frame: best.",
    "main_effects": "Main effects: mean rating per level, 95 % t interval over participants.",
    "participant_profiles": "Each participant's mean rating per combination, ranked best first.",
}


def _num(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{float(value):.{digits}f}"


def _params(params: dict[str, float]) -> str:
    names = ", ".join(params)
    values = ", ".join(f"{v:g}" for v in params.values())
    return f"({names}) = ({values})"


def write_report(
    analysis: Analysis, out_dir: Path, traces: Sequence[Trace] = (), title: str | None = None
) -> dict[str, Any]:
    """Write the report folder and return the summary that went into ``summary.json``."""
    from jinja2 import Environment

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "tables").mkdir(exist_ok=True)
    (out_dir / "figures").mkdir(exist_ok=True)
    data = summary(analysis)
    (out_dir / "summary.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n",
                                          encoding="utf-8")
    for name, table in tables(analysis).items():
        table.to_csv(out_dir / "tables" / f"{name}.csv", index=False)
    pngs = {
        "ratings_map": figures.ratings_map(analysis.layout, analysis.ranking),
        "main_effects": figures.main_effects(analysis.layout),
        "participant_profiles": figures.participant_profiles(analysis.layout, analysis.ranking),
    }
    trace_names = []
    for trace in traces:
        name = f"trace_{trace.label}"
        pngs[name] = figures.trace_figure(trace)
        trace_names.append(name)
    for name, png in pngs.items():
        (out_dir / "figures" / f"{name}.png").write_bytes(png)
    empty = [_params(analysis.layout.params(c)) for c in range(len(analysis.layout.combinations))
             if c not in {item.combination for item in analysis.ranking}]
    template = (resources.files("analysis") / TEMPLATE_FILE).read_text(encoding="utf-8")
    html = Environment(autoescape=True).from_string(template).render(
        title=title or f"Crepitus rating analysis: {Path(analysis.ratings.source).name}",
        s=data,
        incomplete=data["incomplete_cells"],
        empty_combos=empty,
        n_sets=analysis.n_sets,
        max_listed=MAX_LISTED,
        ss_reason=readings.SS_REASON,
        sentences=[paper_sentence(r, analysis.anova.df_resid) for r in analysis.anova.rows],
        bootstrap_reading=readings.bootstrap_reading(analysis),
        rm_reading=readings.repeated_reading(analysis),
        sphericity=readings.sphericity_note(analysis),
        mixed_reading=readings.mixed_reading(analysis),
        ordinal_reading=readings.ordinal_reading(analysis),
        retest_reading=readings.retest_reading(analysis),
        agreement_reading=readings.agreement_reading(analysis),
        images={name: figures.data_uri(png) for name, png in pngs.items()},
        captions=CAPTIONS,
        trace_names=trace_names,
        num=_num,
        fmt_f=lambda v: format_f(float("nan") if v is None else v),
        fmt_p=lambda v: format_p(float("nan") if v is None else v),
        params=_params,
        significance=significance,
    )
    (out_dir / "report.html").write_text(html, encoding="utf-8")
    return data
