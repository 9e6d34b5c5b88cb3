"""Report figures, drawn with matplotlib's object API on the Agg canvas (no pyplot state).

* ratings map: mean rating of every combination, one panel per level of the remaining
  factors (per J level for the paper's design), first two factors as a heat map, values
  annotated, best marked (paper Fig. 8);
* main effects with 95 % t confidence intervals across participants;
* per-participant profiles over the combinations, in ranking order;
* velocity (rad/s) and torque (N·m) traces with sticking shaded (paper Figs. 6 and 9).
"""

from __future__ import annotations

import base64
import io
import itertools
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy import stats

from analysis.best import RankedCombination
from analysis.design import Layout
from analysis.traces import Trace


def _figure(width: float, height: float):  # type: ignore[no-untyped-def]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def png_bytes(figure) -> bytes:  # type: ignore[no-untyped-def]
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _label(value: float) -> str:
    return f"{value:g}"


def ratings_map(layout: Layout, ranking: Sequence[RankedCombination]) -> bytes:
    means = np.full(len(layout.combinations), np.nan)
    for item in ranking:
        means[item.combination] = item.mean
    best = ranking[0].combination if ranking else -1
    n_levels = layout.n_levels
    rows_n = n_levels[0]
    cols_n = n_levels[1] if len(n_levels) > 1 else 1
    panel_levels = list(itertools.product(*(range(n) for n in n_levels[2:])))
    grid = means.reshape(rows_n, cols_n, -1)
    figure = _figure(3.4 * len(panel_levels) + 1.0, 3.4)
    axes = figure.subplots(1, len(panel_levels), squeeze=False)[0]
    image = None
    for panel, levels in enumerate(panel_levels):
        ax = axes[panel]
        values = grid[:, :, panel]
        image = ax.imshow(values, origin="lower", cmap="viridis", vmin=1.0, vmax=3.0,
                          aspect="auto")
        for r, c in itertools.product(range(rows_n), range(cols_n)):
            if np.isfinite(values[r, c]):
                ax.text(c, r, f"{values[r, c]:.2f}", ha="center", va="center",
                        color="white" if values[r, c] < 2.2 else "black", fontsize=9)
            combination = (r * cols_n + c) * len(panel_levels) + panel
            if combination == best:
                ax.add_patch(_rectangle(c, r))
        ax.set_yticks(range(rows_n), [_label(v) for v in layout.levels[0]])
        ax.set_ylabel(layout.factors[0])
        if len(n_levels) > 1:
            ax.set_xticks(range(cols_n), [_label(v) for v in layout.levels[1]])
            ax.set_xlabel(layout.factors[1])
        title = ", ".join(
            f"{layout.factors[2 + i]} = {_label(layout.levels[2 + i][code])}"
            for i, code in enumerate(levels)
        )
        ax.set_title(title or "mean rating")
    if image is not None:
        figure.colorbar(image, ax=list(axes), label="mean rating (1–3)")
    return png_bytes(figure)


def _rectangle(column: int, row: int):  # type: ignore[no-untyped-def]
    from matplotlib.patches import Rectangle

    return Rectangle((column - 0.5, row - 0.5), 1.0, 1.0, fill=False, edgecolor="red",
                     linewidth=3.0, label="best")


def main_effect_intervals(layout: Layout, factor: int) -> list[tuple[float, float, float]]:
    """Per level: (mean, low, high), a 95 % t interval over participants' level means."""
    codes = layout.combination_codes()[:, factor]
    result = []
    for level in range(layout.n_levels[factor]):
        cells = layout.cell_means[:, codes == level]
        per_participant = np.array([
            np.mean(row[~np.isnan(row)]) for row in cells if (~np.isnan(row)).any()
        ])
        mean = float(per_participant.mean())
        if len(per_participant) > 1:
            half = float(stats.t.ppf(0.975, len(per_participant) - 1)
                         * per_participant.std(ddof=1) / np.sqrt(len(per_participant)))
        else:
            half = float("nan")
        result.append((mean, mean - half, mean + half))
    return result


def rating_limits(values: npt.ArrayLike, margin: float = 0.1) -> tuple[float, float]:
    """y-limits for ratings: the paper's 1–3 scale, widened to every finite value shown, so a
    study on another scale (0–10, say) is never clipped."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    lo = min(1.0, float(finite.min())) if finite.size else 1.0
    hi = max(3.0, float(finite.max())) if finite.size else 3.0
    return lo - margin, hi + margin


def main_effects(layout: Layout) -> bytes:
    figure = _figure(3.2 * len(layout.factors), 3.0)
    axes = figure.subplots(1, len(layout.factors), squeeze=False, sharey=True)[0]
    every = [main_effect_intervals(layout, factor) for factor in range(len(layout.factors))]
    limits = rating_limits([value for intervals in every for item in intervals for value in item])
    for factor, ax in enumerate(axes):
        intervals = every[factor]
        x = np.arange(len(intervals))
        means = np.array([m for m, _, _ in intervals])
        errors = np.array([[m - lo, hi - m] for m, lo, hi in intervals]).T
        ax.errorbar(x, means, yerr=np.nan_to_num(errors), marker="o", capsize=4)
        ax.set_xticks(x, [_label(v) for v in layout.levels[factor]])
        ax.set_xlabel(layout.factors[factor])
        ax.set_ylim(*limits)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean rating, 95 % CI")
    return png_bytes(figure)


def participant_profiles(layout: Layout, ranking: Sequence[RankedCombination]) -> bytes:
    order = [item.combination for item in ranking]
    figure = _figure(8.0, 3.4)
    ax = figure.subplots()
    x = np.arange(len(order))
    shown = layout.participants[:30]  # beyond that the lines are unreadable
    for i, participant in enumerate(shown):
        ax.plot(x, layout.cell_means[i, order], marker=".", alpha=0.7, label=participant)
    ax.plot(x, [item.mean for item in ranking], color="black", linewidth=2.5, label="mean")
    ax.set_xlabel("combination, ranked best first")
    ax.set_ylabel("participant's mean rating")
    ax.set_ylim(*rating_limits(layout.cell_means[: len(shown)]))
    ax.grid(alpha=0.3)
    if len(shown) <= 12:
        ax.legend(fontsize=7, ncols=2)
    return png_bytes(figure)


def trace_figure(trace: Trace) -> bytes:
    figure = _figure(8.0, 4.2)
    velocity_ax, torque_ax = figure.subplots(2, 1, sharex=True)
    velocity_ax.plot(trace.t, trace.phi_dot, linewidth=0.8)
    velocity_ax.set_ylabel("velocity φ̇ (rad/s)")
    if trace.components:
        torque_ax.plot(trace.t, trace.torque, linewidth=1.0, color="black", label="T (sum)")
        for name, torque in trace.components.items():
            torque_ax.plot(trace.t, torque, linewidth=0.7, label=name)
        torque_ax.legend(loc="upper right", fontsize="small", ncol=len(trace.components) + 1)
    else:
        torque_ax.plot(trace.t, trace.torque, linewidth=0.8, color="tab:red")
    torque_ax.set_ylabel("torque T (N·m)")
    torque_ax.set_xlabel("time t (s)")
    for ax in (velocity_ax, torque_ax):
        ax.fill_between(trace.t, 0, 1, where=trace.stick, step="mid", alpha=0.2,
                        color="gray", transform=ax.get_xaxis_transform(), label="sticking")
        ax.grid(alpha=0.3)
    parts = f"; components: {', '.join(trace.components)}" if trace.components else ""
    velocity_ax.set_title(f"{trace.label} (shaded: sticking{parts})")
    return png_bytes(figure)
