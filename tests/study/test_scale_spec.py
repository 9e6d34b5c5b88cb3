"""The ``[scale]`` table of an experiment file: its default and its validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.study.design import load_design, parse_design
from backend.study.errors import DesignError
from backend.study.schema import MAX_SCALE_STEPS, MAX_STEP_DECIMALS

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"

WITHOUT_SCALE = """
name = "noscale"
version = "1"
title = "No scale table"
[protocol]
sets = 1
method = "random"
trial_seconds = 10
[factors]
T_k = [0.1, 0.2]
[fixed]
T_smax = 0.8
J = 0.01
k_r = 100
"""


def with_scale(table: str) -> str:
    return WITHOUT_SCALE + table


ZERO_TO_TEN = """
[scale]
min = 0
max = 10
step = 1
[[scale.anchors]]
value = 0
text = "nothing like it"
[[scale.anchors]]
value = 10
text = "exactly like my patients"
"""


def test_a_file_without_scale_gets_the_papers_scale() -> None:
    design = parse_design(WITHOUT_SCALE, "noscale.toml")
    paper = load_design(EXPERIMENTS / "crepitus_rating.toml")  # states the paper's explicitly
    assert design.scale == paper.scale
    assert design.scale.decimals == 2


def test_a_zero_to_ten_scale_in_whole_steps_loads() -> None:
    scale = parse_design(with_scale(ZERO_TO_TEN), "ten.toml").scale
    assert (scale.minimum, scale.maximum, scale.step, scale.decimals) == (0.0, 10.0, 1.0, 0)
    assert [(a.value, a.text) for a in scale.anchors] == [
        (0.0, "nothing like it"),
        (10.0, "exactly like my patients"),
    ]
    assert scale.validate(7) == 7.0


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("max = 10", "max = 0", "scale: min (0.0) must be < max (0.0)"),
        ("max = 10", "max = -5", "scale: min (0.0) must be < max (-5.0)"),
        ("step = 1", "step = 3", "(max - min) / step must be a whole number"),
        ("step = 1", "step = 20", "(max - min) / step must be a whole number"),
        ("step = 1", "step = 0", "scale.step: Input should be greater than 0"),
        ("value = 10", "value = 11", "anchor value 11.0 must lie on the scale, 0.0 to 10.0"),
        ("value = 10", "value = 2.5", "anchor value 2.5 must lie on the scale"),
        ("value = 10", "value = 0", "anchor values must be distinct"),
        ('text = "nothing like it"', 'text = ""', "scale.anchors.0.text"),
        ("step = 1", "step = 0.0000001", f"at most {MAX_STEP_DECIMALS}"),
        ("step = 1", "step = 0.0001", f"at most {MAX_SCALE_STEPS}"),
        ("max = 10", "max = nan", "must be finite"),
        ("min = 0", "min = 0\ncolour = 1", "scale.colour: unknown field"),
    ],
)
def test_a_bad_scale_is_refused_naming_the_field_and_the_rule(
    old: str, new: str, words: str
) -> None:
    text = with_scale(ZERO_TO_TEN)
    assert old in text
    with pytest.raises(DesignError) as error:
        parse_design(text.replace(old, new, 1), "bad.toml")
    message = str(error.value)
    assert message.startswith("bad.toml: invalid experiment: scale")
    assert words in message


def test_a_scale_without_anchors_is_refused() -> None:
    text = with_scale("[scale]\nmin = 0\nmax = 10\nstep = 1\nanchors = []\n")
    with pytest.raises(DesignError, match=r"scale\.anchors: List should have at least 1 item"):
        parse_design(text, "bad.toml")
