"""The rating scale: range, resolution and anchor statements (paper section 4.2).

The paper's participants rated similarity to real crepitus from 1 to 3 and were allowed decimal
values such as 2.5; the lab uses a 0.05 grid. No value is ever pre-selected.

Each experiment file's ``[scale]`` table defines its scale (the paper's when absent,
:data:`backend.study.schema.PAPER_SCALE`); the API hands it to the participant's screen and the
console, which repeat none of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import Decimal

from backend.study.errors import RatingRejected

#: Relative tolerance for "on the grid": float steps such as 2.35 / 0.05 are not exact integers.
GRID_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class Anchor:
    """A labelled point of the scale, e.g. 3 — "I have treated patients with …"."""

    value: float
    text: str


@dataclass(frozen=True, slots=True)
class RatingScale:
    """A bounded rating scale with a fixed step.

    Attributes:
        minimum: the lowest accepted rating (the paper: 1.0).
        maximum: the highest accepted rating (the paper: 3.0).
        step: the resolution (0.05); every rating is ``minimum + k·step`` for an integer k.
        anchors: the anchor statements, lowest value first.
    """

    minimum: float
    maximum: float
    step: float
    anchors: tuple[Anchor, ...]

    @property
    def decimals(self) -> int:
        """Decimal places a rating is stored with (2 for a 0.05 step)."""
        exponent = Decimal(repr(self.step)).normalize().as_tuple().exponent
        return max(0, -int(exponent))

    def on_grid(self, value: float) -> bool:
        """Whether ``value`` is ``minimum + k·step`` for an integer k, within float tolerance."""
        steps = (value - self.minimum) / self.step
        return abs(steps - round(steps)) <= GRID_TOLERANCE * max(1.0, abs(steps))

    def describe(self) -> str:
        """``"a number from 1.0 to 3.0 in steps of 0.05"``, for error messages."""
        return f"a number from {self.minimum} to {self.maximum} in steps of {self.step}"

    def validate(self, value: object) -> float:
        """Check a submitted rating and return it rounded to the grid's decimals.

        Raises:
            RatingRejected: for a non-number, NaN/infinity, a value out of range or off the grid.
        """
        accepted = self.describe()
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise RatingRejected(f"rating must be a number, got {value!r}; accepted: {accepted}")
        number = float(value)
        if not math.isfinite(number):
            raise RatingRejected(f"rating must be finite, got {number!r}; accepted: {accepted}")
        slack = GRID_TOLERANCE * self.step
        if number < self.minimum - slack or number > self.maximum + slack:
            raise RatingRejected(f"rating {number!r} is out of range; accepted: {accepted}")
        if not self.on_grid(number):
            raise RatingRejected(
                f"rating {number!r} is not on the {self.step} grid; accepted: {accepted}"
            )
        steps = round((number - self.minimum) / self.step)
        return round(self.minimum + steps * self.step, self.decimals)
