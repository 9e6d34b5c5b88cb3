"""The crepitus model's parameters (paper section 3.2).

A :class:`StickSlipParams` is immutable and validated on construction, so an instance that exists
is always safe to hand to the 1 kHz control loop. Parameter sets cross into the loop only as
whole objects swapped between trials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

#: Paper symbol → attribute name. Experiment files, CSV exports and the analysis use the symbols.
SYMBOLS: Final = MappingProxyType(
    {
        "J": "inertia",
        "k_r": "rotary_stiffness",
        "T_k": "kinetic_torque",
        "T_smax": "max_static_torque",
    }
)

#: Units of each paper symbol, for headers, reports and error messages.
UNITS: Final = MappingProxyType({"J": "kg·m²", "k_r": "N·m/rad", "T_k": "N·m", "T_smax": "N·m"})


@dataclass(frozen=True, slots=True)
class StickSlipParams:
    """Parameters of the stick-slip crepitus model.

    Attributes:
        inertia: J, inertia moment of the imaginary object [kg·m²]; must be > 0.
        rotary_stiffness: k_r, rotary spring constant holding the object [N·m/rad]; must be > 0.
        kinetic_torque: T_k, kinetic friction torque while slipping [N·m]; 0 ≤ T_k < T_smax.
        max_static_torque: T_smax, maximum static friction torque, the peak torque presented
            to the trainee [N·m].

    Raises:
        ValueError: naming the field (by its paper symbol) and the rule it breaks.
    """

    inertia: float
    rotary_stiffness: float
    kinetic_torque: float
    max_static_torque: float

    def __post_init__(self) -> None:
        for symbol, attribute in SYMBOLS.items():
            value = getattr(self, attribute)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(
                    f"{symbol} ({attribute}) must be a number in {UNITS[symbol]}, "
                    f"got {value!r}"
                )
            if not math.isfinite(value):
                raise ValueError(f"{symbol} ({attribute}) must be finite, got {value!r}")
            object.__setattr__(self, attribute, float(value))
        if self.inertia <= 0.0:
            raise ValueError(f"J (inertia) must be > 0 kg·m², got {self.inertia!r}")
        if self.rotary_stiffness <= 0.0:
            raise ValueError(
                f"k_r (rotary_stiffness) must be > 0 N·m/rad, got {self.rotary_stiffness!r}"
            )
        if self.kinetic_torque < 0.0:
            raise ValueError(f"T_k (kinetic_torque) must be ≥ 0 N·m, got {self.kinetic_torque!r}")
        if not self.kinetic_torque < self.max_static_torque:
            raise ValueError(
                "T_k (kinetic_torque) must be < T_smax (max_static_torque), got "
                f"T_k={self.kinetic_torque!r}, T_smax={self.max_static_torque!r}"
            )

    @classmethod
    def from_symbols(cls, values: dict[str, float]) -> StickSlipParams:
        """Build from the paper's symbols, e.g. ``{"T_k": 0.1, "T_smax": 0.8, "J": 0.0025,
        "k_r": 100}``. Unknown or missing symbols raise ``ValueError`` listing the accepted ones.
        """
        unknown = sorted(set(values) - set(SYMBOLS))
        missing = sorted(set(SYMBOLS) - set(values))
        if unknown or missing:
            parts = []
            if unknown:
                parts.append(f"unknown {', '.join(unknown)}")
            if missing:
                parts.append(f"missing {', '.join(missing)}")
            raise ValueError(
                f"model parameters: {'; '.join(parts)} (accepted: {', '.join(SYMBOLS)})"
            )
        return cls(**{SYMBOLS[symbol]: value for symbol, value in values.items()})

    def as_symbols(self) -> dict[str, float]:
        """The parameters keyed by paper symbol (J, k_r, T_k, T_smax)."""
        return {symbol: getattr(self, attribute) for symbol, attribute in SYMBOLS.items()}

    @property
    def natural_frequency(self) -> float:
        """ω = √(k_r / J), the slipping object's angular frequency [rad/s]."""
        return math.sqrt(self.rotary_stiffness / self.inertia)


#: The reference combination chosen by the paper's author-therapist (section 4.1).
PAPER_REFERENCE: Final = StickSlipParams(
    inertia=0.01, rotary_stiffness=100.0, kinetic_torque=0.15, max_static_torque=0.65
)
#: The best-rated combination of the paper's experiment (section 4.3).
PAPER_BEST: Final = StickSlipParams(
    inertia=0.0025, rotary_stiffness=100.0, kinetic_torque=0.1, max_static_torque=0.8
)
