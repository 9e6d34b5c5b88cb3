"""Planted effects are recovered by the paper's ANOVA, absent ones are not."""

from __future__ import annotations

from analysis.pipeline import analyze
from analysis.synthetic import PAPER_LEVELS, SyntheticStudy, generate

from .conftest import ratings_of


def test_same_seed_same_table_other_seed_differs() -> None:
    assert generate().equals(generate())
    assert not generate().equals(generate(SyntheticStudy(seed=1)))


def test_design_is_27_combinations_times_two_sets() -> None:
    frame = generate()
    per_set = frame.groupby(["participant", "set"]).size()
    assert (per_set == 27).all()
    assert frame.groupby(["participant", "set", "T_k", "T_smax", "J"]).size().max() == 1
    for name, levels in PAPER_LEVELS.items():
        assert sorted(frame[name].unique().tolist()) == list(levels)
    assert frame["rating"].between(1, 3).all()


def test_planted_effects_recovered_absent_ones_not() -> None:
    study = SyntheticStudy(
        n_participants=8,
        effects={"T_k": (0.0, 0.0, 0.0), "T_smax": (-0.4, 0.0, 0.4), "J": (0.25, 0.0, -0.25)},
        seed=7,
    )
    result = analyze(ratings_of(generate(study)), n_resamples=50)
    p = {row.term: row.p for row in result.anova.rows}
    assert p["T_smax"] < 1e-6
    assert p["J"] < 1e-3
    assert p["T_k"] > 0.05
    assert p["T_k:T_smax:J"] > 0.05
    assert result.ranking[0].params["T_smax"] == 0.8
    assert result.ranking[0].params["J"] == 0.0025


def test_planted_interaction_is_found() -> None:
    study = SyntheticStudy(n_participants=10, effects={}, interaction=0.8, seed=11)
    result = analyze(ratings_of(generate(study)), n_resamples=50)
    assert result.anova.row("T_smax:J").p < 1e-3
    assert result.anova.row("T_k").p > 0.05
