"""A generated "paper-like" rating study, for tests, demos and benchmarks.

The paper's design (section 4.1): T_k ∈ {0.1, 0.15, 0.25} N·m, T_smax ∈ {0.5, 0.65, 0.8} N·m,
J ∈ {0.0025, 0.01, 0.03} kg·m², k_r fixed at 100 N·m/rad; 27 combinations, each rated once per
set, two sets per participant, ratings 1–3 in steps of ``rating_step``. Effects are planted as
additive shifts per factor level, so tests can check that an analysis finds what was planted
and nothing else. Nothing here knows the analysis' answers; it only draws data.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Final

import numpy as np
import pandas as pd

PAPER_LEVELS: Final = MappingProxyType(
    {"T_k": (0.1, 0.15, 0.25), "T_smax": (0.5, 0.65, 0.8), "J": (0.0025, 0.01, 0.03)}
)
PAPER_ROTARY_STIFFNESS: Final = 100.0  # k_r, N·m/rad

#: Rating shift per level (same order as PAPER_LEVELS): larger T_smax and smaller J rate higher.
PAPER_LIKE_EFFECTS: Final = MappingProxyType(
    {"T_k": (0.0, 0.0, 0.0), "T_smax": (-0.25, 0.0, 0.25), "J": (0.15, 0.0, -0.15)}
)


@dataclass(frozen=True)
class SyntheticStudy:
    """How to draw a study.

    Attributes:
        n_participants: number of raters (therapists).
        n_sets: repetitions of all combinations per participant.
        effects: rating shift per level of each factor (factor → one value per level).
        interaction: extra shift added where T_smax is at its top level and J at its bottom.
        base_rating: grand mean before shifts.
        participant_sd: SD of each participant's personal offset (rating units).
        noise_sd: SD of the trial-to-trial noise (rating units).
        rating_step: ratings are rounded to multiples of this and clipped to 1–3.
        seed: numpy seed; the same seed gives the same table.
    """

    n_participants: int = 5
    n_sets: int = 2
    effects: Mapping[str, Sequence[float]] = field(default_factory=lambda: PAPER_LIKE_EFFECTS)
    interaction: float = 0.0
    base_rating: float = 2.1
    participant_sd: float = 0.2
    noise_sd: float = 0.35
    rating_step: float = 0.25
    seed: int = 20260301


def generate(study: SyntheticStudy | None = None) -> pd.DataFrame:
    """Draw a long-format ratings table with the export's columns (docs/interfaces.md)."""
    study = study or SyntheticStudy()
    rng = np.random.default_rng(study.seed)
    names = list(PAPER_LEVELS)
    combos = list(itertools.product(*(range(len(PAPER_LEVELS[n])) for n in names)))
    n_combos = len(combos)
    n_trials = study.n_participants * study.n_sets * n_combos
    offsets = rng.normal(0.0, study.participant_sd, study.n_participants)
    orders = np.array([
        rng.permutation(n_combos)
        for _ in range(study.n_participants * study.n_sets)
    ])  # PsychoPy "random": each set a fresh shuffle
    combo_index = orders.reshape(-1)
    codes = np.array(combos)[combo_index]
    participant_index = np.repeat(np.arange(study.n_participants), study.n_sets * n_combos)
    set_number = np.tile(np.repeat(np.arange(1, study.n_sets + 1), n_combos), study.n_participants)
    mean = study.base_rating + offsets[participant_index]
    for column, name in enumerate(names):
        shifts = np.asarray(study.effects.get(name, (0.0, 0.0, 0.0)), dtype=np.float64)
        mean = mean + shifts[codes[:, column]]
    top_smax = codes[:, names.index("T_smax")] == 2
    low_j = codes[:, names.index("J")] == 0
    mean = mean + study.interaction * (top_smax & low_j)
    raw = mean + rng.normal(0.0, study.noise_sd, n_trials)
    rating = np.clip(np.round(raw / study.rating_step) * study.rating_step, 1.0, 3.0)
    width = max(1, len(str(study.n_participants)))
    participant = np.array([f"P{i + 1:0{width}d}" for i in range(study.n_participants)])
    frame = pd.DataFrame({
        "participant": participant[participant_index],
        "session_id": [f"S{i + 1:0{width}d}" for i in participant_index],
        "experiment": "paper_27x2",
        "experiment_version": 1,
        "seed": study.seed,
        "set": set_number,
        "index_in_set": np.tile(np.arange(1, n_combos + 1), study.n_participants * study.n_sets),
        "overall_index": np.tile(np.arange(1, study.n_sets * n_combos + 1),
                                 study.n_participants),
        "T_k": np.asarray(PAPER_LEVELS["T_k"])[codes[:, 0]],
        "T_smax": np.asarray(PAPER_LEVELS["T_smax"])[codes[:, 1]],
        "J": np.asarray(PAPER_LEVELS["J"])[codes[:, 2]],
        "k_r": PAPER_ROTARY_STIFFNESS,
        "rating": rating,
        "status": "rated",
    })
    return frame
