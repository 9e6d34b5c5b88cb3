"""Small adaptive designs for lab tests, and a deterministic simulated rater."""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "experiments" / "adaptive" / "adaptive_best.toml"
QUICK = "adaptive_quick"


def adaptive_experiments(
    folder: Path, budget: int = 9, initial_trials: int = 4, name: str = QUICK,
    extra: str = "",
) -> Path:
    """An experiments folder holding the paper's grid design and, in ``adaptive/``, the shipped
    ``adaptive_best.toml`` renamed ``name`` with a smaller budget and Sobol start."""
    adaptive = folder / "adaptive"
    adaptive.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "experiments" / "crepitus_rating.toml", folder / "crepitus_rating.toml")
    text = SHIPPED.read_text(encoding="utf-8")
    for old, new in (
        ('name = "adaptive_best"', f'name = "{name}"'),
        ("budget = 20", f"budget = {budget}"),
        ("initial_trials = 8", f"initial_trials = {initial_trials}"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    (adaptive / f"{name}.toml").write_text(text + extra, encoding="utf-8")
    return folder


def rating_of(params: Mapping[str, float]) -> float:
    """A smooth true surface (best near T_smax 0.85 N·m, J 0.006 kg·m², T_k 0.1 N·m), on the
    paper's scale (1–3, steps of 0.05): the same stimulus always gets the same rating."""
    value = (
        2.6
        - 2.0 * (params["T_smax"] - 0.85) ** 2
        - 0.15 * math.log(params["J"] / 0.006) ** 2
        - 0.1 * math.log(params["T_k"] / 0.1) ** 2
    )
    return min(3.0, max(1.0, round(round(value / 0.05) * 0.05, 2)))
