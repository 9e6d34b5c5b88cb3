"""A small threshold design for lab tests, and a deterministic simulated two-interval observer."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "experiments" / "threshold_t_smax.toml"
THRESHOLD_QUICK = "threshold_quick"


def threshold_experiments(
    folder: Path,
    budget: int = 6,
    trial_seconds: float = 20.0,
    pause_seconds: float = 1.0,
    name: str = THRESHOLD_QUICK,
) -> Path:
    """An experiments folder holding the paper's grid design and, in ``adaptive/``, the shipped
    ``threshold_t_smax.toml`` renamed ``name`` with a smaller budget and shorter intervals."""
    adaptive = folder / "adaptive"
    adaptive.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "experiments" / "crepitus_rating.toml", folder / "crepitus_rating.toml")
    text = SHIPPED.read_text(encoding="utf-8")
    for old, new in (
        ('name = "threshold_t_smax"', f'name = "{name}"'),
        ("budget = 40", f"budget = {budget}"),
        ("trial_seconds = 20.0", f"trial_seconds = {trial_seconds}"),
        ("pause_seconds = 1.0", f"pause_seconds = {pause_seconds}"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    (adaptive / f"{name}.toml").write_text(text, encoding="utf-8")
    return folder


def chosen_by(first: Mapping[str, float], second: Mapping[str, float]) -> float:
    """A deterministic observer of T_smax: it names the interval whose T_smax is larger when
    they differ by more than 0.05 N·m, else the first (1 = first, 2 = second, the answer's
    value on the threshold scale)."""
    if second["T_smax"] - first["T_smax"] > 0.05:
        return 2.0
    return 1.0
