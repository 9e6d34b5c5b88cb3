import math

import pytest

from backend.study.errors import RatingRejected
from backend.study.scale import Anchor, RatingScale

PAPER = RatingScale(minimum=1.0, maximum=3.0, step=0.05, anchors=(Anchor(1.0, "not at all"),))


@pytest.mark.parametrize(
    ("given", "stored"),
    [
        (1, 1.0),
        (1.0, 1.0),
        (3.0, 3.0),
        (2.5, 2.5),
        (2.35, 2.35),
        (1.05, 1.05),
        (2.9500000001, 2.95),
    ],
)
def test_on_grid_values_are_accepted_and_rounded(given: float, stored: float) -> None:
    assert PAPER.validate(given) == stored


def test_every_grid_point_is_accepted_exactly() -> None:
    values = [PAPER.validate(1.0 + k * 0.05) for k in range(41)]
    assert values == [round(1.0 + k * 0.05, 2) for k in range(41)]
    assert len(set(values)) == 41


@pytest.mark.parametrize(
    ("value", "words"),
    [
        (math.nan, "finite"),
        (math.inf, "finite"),
        (0.95, "out of range"),
        (3.05, "out of range"),
        (0.0, "out of range"),
        (2.33, "not on the 0.05 grid"),
        (1.01, "not on the 0.05 grid"),
        ("2.5", "must be a number"),
        (True, "must be a number"),
        (None, "must be a number"),
    ],
)
def test_bad_values_are_rejected_naming_what_is_accepted(value: object, words: str) -> None:
    with pytest.raises(RatingRejected, match=words) as error:
        PAPER.validate(value)
    assert "from 1.0 to 3.0 in steps of 0.05" in str(error.value)


def test_decimals_follow_the_step() -> None:
    assert PAPER.decimals == 2
    assert RatingScale(0.0, 10.0, 1.0, ()).decimals == 0
    assert RatingScale(0.0, 1.0, 0.125, ()).decimals == 3
