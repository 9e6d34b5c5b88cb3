"""The searched parameter box and its normalized coordinates u ∈ [0, 1] per axis.

A linear parameter maps as u = (x − min)/(max − min), a log one as u = (ln x − ln min)/(ln max −
ln min). A parameter given by ``levels`` is continuous in u for the surrogate but every stimulus
is snapped to its nearest level. Stimuli are rounded to 6 significant digits, so a stimulus stored
as JSON and read back is the same float. :func:`sobol` and :func:`projections` give the
chooser's candidate points in those coordinates. Pure and thread-safe.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.stats import qmc

from backend.model.params import StickSlipParams
from backend.study.adaptive.schema import OptimizeSpec, ParameterSpec

FloatArray = npt.NDArray[np.float64]


def _round(value: float) -> float:
    return float(f"{value:.6g}")


@dataclass(frozen=True, slots=True)
class ParameterSpace:
    """The box of an :class:`OptimizeSpec`: searched symbols in file order, and the fixed ones."""

    symbols: tuple[str, ...]
    specs: tuple[ParameterSpec, ...]
    fixed: dict[str, float]

    @classmethod
    def of(cls, spec: OptimizeSpec) -> ParameterSpace:
        return cls(tuple(spec.parameters), tuple(spec.parameters.values()), dict(spec.fixed))

    @property
    def dimension(self) -> int:
        return len(self.symbols)

    def _ends(self, index: int) -> tuple[float, float, bool]:
        spec = self.specs[index]
        log = spec.scale == "log"
        low, high = spec.lower, spec.upper
        return (math.log(low), math.log(high), True) if log else (low, high, False)

    def to_unit(self, stimulus: dict[str, float]) -> FloatArray:
        """Normalized coordinates of one stimulus (keyed by symbol)."""
        out = np.empty(self.dimension)
        for i, symbol in enumerate(self.symbols):
            low, high, log = self._ends(i)
            value = math.log(stimulus[symbol]) if log else stimulus[symbol]
            out[i] = (value - low) / (high - low)
        return out

    def from_unit(self, u: FloatArray) -> dict[str, float]:
        """The stimulus at normalized ``u`` (clipped to the box, snapped to levels, rounded)."""
        stimulus: dict[str, float] = {}
        for i, symbol in enumerate(self.symbols):
            low, high, log = self._ends(i)
            raw = low + float(np.clip(u[i], 0.0, 1.0)) * (high - low)
            value = math.exp(raw) if log else raw
            levels = self.specs[i].levels
            if levels is not None:
                value = min(levels, key=lambda level: abs(level - value))
            stimulus[symbol] = _round(min(max(value, self.specs[i].lower), self.specs[i].upper))
        return stimulus

    def snap(self, u: FloatArray) -> FloatArray:
        """``u`` moved to the stimulus actually presented (levels, rounding)."""
        return self.to_unit(self.from_unit(u))

    def params(self, stimulus: dict[str, float]) -> StickSlipParams:
        """The full model (J, k_r, T_k, T_smax) of a stimulus."""
        return StickSlipParams.from_symbols({**self.fixed, **stimulus})


def projections(point: FloatArray) -> FloatArray:
    """``point`` moved onto every face, edge and corner of the box (3^d − 1 points: each axis
    kept, set to 0 or set to 1). Optima on the box's boundary are common (the paper's best cell
    lay on its grid's edge), and a random candidate set almost never holds the boundary."""
    d = point.shape[0]
    rows = []
    for choice in itertools.product((None, 0.0, 1.0), repeat=d):
        if all(c is None for c in choice):
            continue
        rows.append([point[i] if c is None else c for i, c in enumerate(choice)])
    return np.array(rows, dtype=np.float64)


@functools.lru_cache(maxsize=64)
def sobol(dimension: int, seed: int, count: int) -> FloatArray:
    """The first ``count`` points of a scrambled Sobol sequence (cached; read-only)."""
    sampler = qmc.Sobol(dimension, scramble=True, seed=seed)
    points = sampler.random(1 << max(0, (count - 1).bit_length()))[:count]
    points.setflags(write=False)
    return points
