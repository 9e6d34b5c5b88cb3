"""Training figures: confusion matrices and learning curves (matplotlib object API, Agg).

Each function returns the matplotlib ``Figure`` so tests can read back the plotted data
(``figure.axes[0].images[0].get_array()``, line data); ``analysis.figures.png_bytes`` turns it
into a PNG for the report.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.special import expit

from analysis.figures import _figure
from analysis.training.confusion import Confusion
from analysis.training.learning import Learning

MAX_TRAINEE_LINES = 30  # beyond that the lines are unreadable; the class line is always drawn


def confusion_figure(matrix: Confusion):  # type: ignore[no-untyped-def]
    """Counts as a heat map, rows the truth and columns the answer, each cell annotated."""
    size = 1.0 + 0.55 * len(matrix.levels)
    figure = _figure(max(4.0, size + 1.5), max(3.4, size))
    ax = figure.subplots()
    counts = matrix.counts
    image = ax.imshow(counts, cmap="Blues", vmin=0, vmax=max(int(counts.max()), 1))
    top = counts.max() if counts.size else 0
    for r, c in itertools.product(range(counts.shape[0]), range(counts.shape[1])):
        ax.text(c, r, str(int(counts[r, c])), ha="center", va="center", fontsize=8,
                color="white" if counts[r, c] > top / 2 else "black")
    ticks = range(len(matrix.levels))
    ax.set_xticks(ticks, list(matrix.levels), rotation=45 if len(matrix.levels) > 4 else 0,
                  ha="right" if len(matrix.levels) > 4 else "center")
    ax.set_yticks(ticks, list(matrix.levels))
    ax.set_xlabel("answer")
    ax.set_ylabel("truth")
    ax.set_title(f"{matrix.question} ({matrix.question_type}), n = {matrix.n}")
    figure.colorbar(image, ax=ax, label="answers")
    return figure


def class_curve(learning: Learning) -> tuple[np.ndarray, np.ndarray]:
    """Session indices and the pooled accuracy of all trainees' answers in each."""
    sessions = sorted({p.session_index for p in learning.curve})
    correct = {s: 0 for s in sessions}
    total = {s: 0 for s in sessions}
    for point in learning.curve:
        correct[point.session_index] += point.correct
        total[point.session_index] += point.n
    return (np.asarray(sessions, dtype=np.float64),
            np.asarray([correct[s] / total[s] for s in sessions], dtype=np.float64))


def learning_figure(learning: Learning):  # type: ignore[no-untyped-def]
    """Accuracy by session index: one thin line per trainee (up to 30), the class in black
    and, when fitted, the mixed model's curve for an average trainee (dashed)."""
    figure = _figure(8.0, 3.6)
    ax = figure.subplots()
    trainees = list(dict.fromkeys(p.participant for p in learning.curve))
    for trainee in trainees[:MAX_TRAINEE_LINES]:
        points = [p for p in learning.curve if p.participant == trainee]
        ax.plot([p.session_index for p in points], [p.rate for p in points], marker=".",
                alpha=0.45, linewidth=0.9, label=trainee)
    if learning.curve:
        x, y = class_curve(learning)
        ax.plot(x, y, color="black", linewidth=2.5, marker="o", label="class")
        model = learning.model
        if model.skipped_reason is None:
            grid = np.linspace(x.min(), x.max(), 50)
            ax.plot(grid, expit(model.intercept + model.slope_per_session * (grid - 1.0)),
                    color="tab:red", linestyle="--", linewidth=2.0,
                    label="mixed model, average trainee")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("session index")
    ax.set_ylabel("accuracy (share correct)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    if len(trainees) <= 12:
        ax.legend(fontsize=7, ncols=2)
    else:
        handles = [h for h in ax.get_lines() if h.get_label() in
                   ("class", "mixed model, average trainee")]
        ax.legend(handles=handles, fontsize=7)
    return figure
