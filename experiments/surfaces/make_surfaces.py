"""Write the shipped true-rating surfaces (docs/adaptive.md explains the derivation).

``paper.csv``: the paper's additive main-effects model. The level effects come from its F values
(F(2, 108): T_smax 31.6, J 11.2, T_k 2.29). With 45 participant × cell means per level and the
residual mean square taken as 0.33² (the paper's SD), Σ effect² = 2·F·MS/45, i.e. symmetric
effects of ±0.277 (T_smax, higher rates higher), ±0.165 (J, lower rates higher) and ±0.075 (T_k,
lower rates higher, where the best cell lies). The grand mean makes the paper's best cell
(T_k, T_smax, J) = (0.1, 0.8, 0.0025) rate 2.5. Outside the paper's grid each main effect is
extended with the slope of its nearest segment (T_smax linear in N·m, T_k and J in log).

``interior.csv``: a smooth bump with its optimum inside the box, away from every grid cell:
1.3 + 1.3·exp(−½‖(u − c)/0.35‖²) in the normalized box of experiments/adaptive_best.toml
(T_k and J log), c at (T_k, T_smax, J) = (0.13 N·m, 0.72 N·m, 0.006 kg·m²).

Run: ``.venv/bin/python experiments/surfaces/make_surfaces.py``.
"""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

HERE = Path(__file__).parent
BOX = {"T_k": (0.08, 0.3, True), "T_smax": (0.45, 1.0, False), "J": (0.002, 0.04, True)}
PAPER = {
    "T_k": ((0.1, 0.15, 0.25), (0.075, 0.0, -0.075), True),
    "T_smax": ((0.5, 0.65, 0.8), (-0.277, 0.0, 0.277), False),
    "J": ((0.0025, 0.01, 0.03), (0.165, 0.0, -0.165), True),
}
BEST = 2.5
GRAND = BEST - sum(max(effects) for _, effects, _ in PAPER.values())


def _effect(symbol: str, value: float) -> float:
    levels, effects, log = PAPER[symbol]
    x = [math.log(v) if log else v for v in levels]
    t = math.log(value) if log else value
    segment = 0 if t <= x[1] else 1
    slope = (effects[segment + 1] - effects[segment]) / (x[segment + 1] - x[segment])
    return effects[segment] + slope * (t - x[segment])


def paper_mean(point: dict[str, float]) -> float:
    mean = GRAND + sum(_effect(symbol, value) for symbol, value in point.items())
    return min(max(mean, 1.0), 3.0)


def _unit(symbol: str, value: float) -> float:
    low, high, log = BOX[symbol]
    if log:
        return math.log(value / low) / math.log(high / low)
    return (value - low) / (high - low)


def interior_mean(point: dict[str, float]) -> float:
    centre = {"T_k": 0.13, "T_smax": 0.72, "J": 0.006}
    d2 = sum(((_unit(s, v) - _unit(s, centre[s])) / 0.35) ** 2 for s, v in point.items())
    return 1.3 + 1.3 * math.exp(-0.5 * d2)


def _axis(symbol: str, count: int) -> list[float]:
    low, high, log = BOX[symbol]
    out = []
    for i in range(count):
        f = i / (count - 1)
        out.append(low * (high / low) ** f if log else low + f * (high - low))
    return [float(f"{v:.6g}") for v in out]


def write(path: Path, axes: dict[str, list[float]], mean: object) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*axes, "mean"])
        for values in itertools.product(*axes.values()):
            point = dict(zip(axes, values, strict=True))
            writer.writerow([*values, f"{mean(point):.4f}"])  # type: ignore[operator]


def main() -> None:
    paper_axes = {
        s: sorted({BOX[s][0], *PAPER[s][0], BOX[s][1]}) for s in ("T_k", "T_smax", "J")
    }
    write(HERE / "paper.csv", paper_axes, paper_mean)
    write(HERE / "interior.csv", {s: _axis(s, 13) for s in BOX}, interior_mean)


if __name__ == "__main__":
    main()
