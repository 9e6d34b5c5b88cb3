"""Write one report folder: ``report.html`` (self-contained), ``tables/*.csv``, ``figures/*.png``
and ``summary.json``."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from analysis import figures, readings
from analysis.pipeline import Analysis
from analysis.summary import summary, tables
from analysis.traces import Trace
from analysis.wording import format_f, format_p, paper_sentence, significance

MAX_LISTED = 40  # longer lists (ranking, incomplete cells) are cut in the HTML, full in CSV

_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{{ title }}</title>
<style>
body{font-family:system-ui,sans-serif;max-width:70rem;margin:1rem auto;padding:0 1rem;color:#222}
table{border-collapse:collapse;margin:.5rem 0 1rem}td,th{border:1px solid #ccc;padding:.2rem .5rem;
text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}img{max-width:100%}
.note{background:#fff8e1;padding:.4rem .7rem;border-left:4px solid #f0b400}
.reading{font-style:italic}
</style></head><body>
<h1>{{ title }}</h1>
<h2>Data</h2>
<p>Source: <code>{{ s.source }}</code>. {{ s.n_rows_read }} rows read; {{ s.n_ratings }} ratings
used from {{ s.n_participants }} participants; factors {{ s.factors|join(", ") }}.</p>
{% if s.excluded_rows %}<p class="note">Excluded rows: {% for reason, n in s.excluded_rows.items() %}
{{ n }} ({{ reason }}){{ "," if not loop.last }}{% endfor %}. Only rows with status
<code>rated</code> and a rating count.</p>{% endif %}
{% if s.participants_without_ratings %}<p class="note">Participants in the input without any
usable rating: {{ s.participants_without_ratings|join(", ") }}.</p>{% endif %}
{% if incomplete %}<p class="note">{{ incomplete|length }} participant × combination cell(s) have
fewer ratings than the {{ n_sets }} sets{% if empty_combos %}; combinations with no data at all:
{{ empty_combos|join("; ") }}{% endif %}. Cells are averaged over the ratings they have.</p>
<table><tr><th class="l">participant</th>{% for f in s.factors %}<th>{{ f }}</th>{% endfor %}
<th>ratings</th></tr>{% for c in incomplete[:max_listed] %}<tr><td class="l">{{ c.participant }}</td>
{% for f in s.factors %}<td>{{ "%g"|format(c.params[f]) }}</td>{% endfor %}<td>{{ c.n_ratings }} of
{{ c.expected }}</td></tr>{% endfor %}</table>{% endif %}
<p>{{ ss_reason }} This table: {{ s.ss_type }}.</p>

<h2>The paper's ANOVA</h2>
<p>Full-factorial {{ s.factors|length }}-way ANOVA with all interactions on the
{{ s.n_cells }} participant × combination means (each participant's sets averaged),
{{ s.anova_residual.df }} residual degrees of freedom (paper section 4.3).</p>
<table><tr><th class="l">term</th><th>SS</th><th>df</th><th>MS</th><th>F</th><th>p</th>
<th>partial η²</th></tr>
{% for r in s.anova %}<tr><td class="l">{{ r.term }}</td><td>{{ num(r.sum_sq, 4) }}</td>
<td>{{ r.df }}</td><td>{{ num(r.mean_sq, 4) }}</td><td>{{ fmt_f(r.F) }}</td><td>{{ fmt_p(r.p) }}</td>
<td>{{ num(r.partial_eta_sq, 3) }}</td></tr>{% endfor %}
<tr><td class="l">Residual</td><td>{{ num(s.anova_residual.sum_sq, 4) }}</td>
<td>{{ s.anova_residual.df }}</td><td colspan="4"></td></tr></table>
<ul>{% for line in sentences %}<li>{{ line }}</li>{% endfor %}</ul>

<h2>Best parameters</h2>
<p>Best: {{ params(s.best.params) }}, mean {{ num(s.best.mean, 2) }}, SD {{ num(s.best.sd, 2) }}
over participants. Participants' values: {% for p, v in s.best.participant_means.items() %}
{{ p }} {{ num(v, 2) }}{{ "," if not loop.last }}{% endfor %}.</p>
<p class="reading">{{ bootstrap_reading }}</p>
<table><tr><th>rank</th>{% for f in s.factors %}<th>{{ f }}</th>{% endfor %}<th>mean</th><th>SD</th>
<th>participants</th><th>participant's own top</th><th>P(best)</th></tr>
{% for r in s.ranking[:max_listed] %}<tr><td>{{ loop.index }}</td>{% for f in s.factors %}
<td>{{ "%g"|format(r.params[f]) }}</td>{% endfor %}<td>{{ num(r.mean, 3) }}</td>
<td>{{ num(r.sd, 3) }}</td><td>{{ r.n_participants }}</td><td>{{ r.participant_tops }}</td>
<td>{{ num(r.p_best, 3) }}</td></tr>{% endfor %}</table>
<p>"Participant's own top" counts participants whose highest mean is that combination (tied
tops count for each tied combination). The full ranking is in <code>tables/ranking.csv</code>.</p>
{% for name in ["ratings_map", "main_effects", "participant_profiles"] %}
<figure><img alt="{{ name }}" src="{{ images[name] }}"><figcaption>{{ captions[name] }}</figcaption></figure>
{% endfor %}

<h2>Beyond the paper</h2>
<h3>Repeated-measures ANOVA (participant as subject)</h3>
<p class="reading">{{ rm_reading }}</p>
{% if s.repeated_measures.rows %}<table><tr><th class="l">term</th><th>F</th><th>df</th>
<th>df error</th><th>p</th><th>GG ε</th><th>p (GG)</th><th>Mauchly W</th><th>p (Mauchly)</th></tr>
{% for r in s.repeated_measures.rows %}<tr><td class="l">{{ r.term }}</td><td>{{ fmt_f(r.F) }}</td>
<td>{{ num(r.df, 0) }}</td><td>{{ num(r.df_resid, 0) }}</td><td>{{ fmt_p(r.p) }}</td>
<td>{{ num(r.gg_epsilon, 3) }}</td><td>{{ fmt_p(r.p_gg) }}</td><td>{{ num(r.mauchly_w, 3) }}</td>
<td>{{ fmt_p(r.mauchly_p) }}</td></tr>{% endfor %}</table>
<p>{{ sphericity }} Computed with {{ s.repeated_measures.method }}.</p>{% endif %}
<h3>Linear mixed model (random intercept per participant)</h3>
<p class="reading">{{ mixed_reading }}</p>
{% if s.mixed_model.rows %}<table><tr><th class="l">term</th><th>Wald χ²</th><th>df</th><th>p</th>
</tr>{% for r in s.mixed_model.rows %}<tr><td class="l">{{ r.term }}</td><td>{{ num(r.chi2, 2) }}</td>
<td>{{ r.df }}</td><td>{{ fmt_p(r.p) }}</td></tr>{% endfor %}</table>
<p>REML fit on every rating; participant variance {{ num(s.mixed_model.participant_variance, 4) }},
residual variance {{ num(s.mixed_model.residual_variance, 4) }}; converged:
{{ s.mixed_model.converged }}.{% if s.mixed_model.warnings %} Fitting notes:
{{ s.mixed_model.warnings|join("; ") }}.{% endif %}</p>{% endif %}
<h3>Ordinal model (cumulative logit)</h3>
<p class="reading">{{ ordinal_reading }}</p>
{% if s.ordinal_model.rows %}<table><tr><th class="l">factor</th><th>Wald χ²</th><th>df</th><th>p</th>
<th>log-odds shift per level</th></tr>{% for r in s.ordinal_model.rows %}<tr><td class="l">{{ r.term }}</td>
<td>{{ num(r.chi2, 2) }}</td><td>{{ r.df }}</td><td>{{ fmt_p(r.p) }}</td>
<td>{% for v in s.ordinal_model.level_shifts[r.term] %}{{ num(v, 2) }}{{ ", " if not loop.last }}{% endfor %}</td>
</tr>{% endfor %}</table><p>Main effects only; ratings grouped to the nearest half point.
Converged: {{ s.ordinal_model.converged }}.</p>{% endif %}
<h3>Test–retest reliability (set 1 vs set 2)</h3>
<p class="reading">{{ retest_reading }}</p>
{% if s.test_retest %}<table><tr><th class="l">participant</th><th>combinations</th><th>ICC(2,1)</th>
<th>Pearson r</th></tr>{% for r in s.test_retest[:max_listed] %}<tr><td class="l">{{ r.participant }}</td>
<td>{{ r.n_combinations }}</td><td>{{ num(r.icc2_1, 3) }}</td><td>{{ num(r.pearson_r, 3) }}</td></tr>
{% endfor %}</table>{% endif %}
<h3>Inter-rater agreement</h3>
<p class="reading">{{ agreement_reading }}</p>
{% if trace_names %}<h2>Traces</h2>
{% for name in trace_names %}<figure><img alt="{{ name }}" src="{{ images[name] }}">
<figcaption>Velocity and presented torque, sticking shaded ({{ name }}).</figcaption></figure>
{% endfor %}{% endif %}
</body></html>
"""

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
    html = Environment(autoescape=True).from_string(_TEMPLATE).render(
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
