from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from analysis import figures
from analysis.best import rank_combinations
from analysis.design import build_layout
from analysis.ratings import Ratings
from analysis.traces import Trace

from .conftest import FACTORS

PNG = b"\x89PNG\r\n\x1a\n"


def test_figures_are_png(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    ranking = rank_combinations(layout)
    t = np.linspace(0, 1, 200)
    trace = Trace("demo", t, np.sin(t), np.cos(t), t < 0.5)
    for png in (figures.ratings_map(layout, ranking), figures.main_effects(layout),
                figures.participant_profiles(layout, ranking), figures.trace_figure(trace)):
        assert png.startswith(PNG)
        assert len(png) > 5_000
    assert figures.data_uri(PNG).startswith("data:image/png;base64,")


def test_main_effect_interval_is_a_t_interval_over_participants(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, FACTORS)
    intervals = figures.main_effect_intervals(layout, FACTORS.index("T_smax"))
    frame = paper_like.frame
    for level, (mean, low, high) in zip(layout.levels[1], intervals, strict=True):
        per = frame[frame["T_smax"] == level].groupby("participant")["rating"].mean()
        half = stats.t.ppf(0.975, len(per) - 1) * per.std(ddof=1) / np.sqrt(len(per))
        assert mean == pytest.approx(per.mean())
        assert (low, high) == pytest.approx((per.mean() - half, per.mean() + half))


def test_two_factor_map(paper_like: Ratings) -> None:
    layout = build_layout(paper_like.frame, ("T_smax", "J"))
    assert figures.ratings_map(layout, rank_combinations(layout)).startswith(PNG)


def test_rating_limits_keep_the_paper_scale_and_never_clip_another() -> None:
    from analysis.figures import rating_limits

    assert rating_limits([1.2, 2.9]) == pytest.approx((0.9, 3.1))  # the paper's 1–3
    assert rating_limits([0.0, 7.5, float("nan")]) == pytest.approx((-0.1, 7.6))  # 0–10
    assert rating_limits([]) == pytest.approx((0.9, 3.1))
