"""Questions and case sets in experiment files (issue 13): what loads, and clear errors naming
the field for what does not."""

from __future__ import annotations

import pytest

from backend.study.design import parse_design
from backend.study.errors import DesignError, InvalidInput
from backend.study.presets import load_preset
from backend.study.questions import RATING_QUESTION, QuestionSpec, check_answers, is_correct
from backend.study.schema import PAPER_SCALE
from backend.study.trials import build_trial_list

HEAD = """
name = "t"
version = "1"
title = "t"
[protocol]
sets = 3
method = "random"
trial_seconds = 5.0
[[questions]]
id = "symptom"
type = "choice"
prompt = "Which?"
options = ["crepitus", "normal"]
[[questions]]
id = "where"
type = "range"
prompt = "Where?"
required = false
"""
CASES = """
[[cases]]
id = "a"
preset = "crepitus-flexion-mid-range"
truth = { symptom = "crepitus", where = [0.5, 1.3] }
[[cases]]
id = "b"
preset = "spasticity-mas0"
truth = { symptom = "normal" }
"""


def test_a_case_set_loads_with_each_case_sets_times_and_its_preset_model() -> None:
    design = parse_design(HEAD + CASES, "t.toml")
    assert design.trial_count == 6 and design.spec.session_mode == "practice"
    trials = build_trial_list(design, 11)
    assert sorted(t.combination for t in trials) == [0, 0, 0, 1, 1, 1]
    for trial in trials:  # the trial renders its case's preset, as presets/ has it
        preset = design.spec.cases[trial.combination].preset
        assert trial.model.as_dict() == load_preset(preset).as_dict()
    assert [t.combination for t in trials] == [t.combination for t in build_trial_list(design, 11)]


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (CASES.replace("spasticity-mas0", "no-such-preset"), "cases[1] (b).preset: unknown preset"),
        (
            CASES.replace('symptom = "normal"', 'symptom = "gout"'),
            "cases[1] (b).truth.symptom: answers.symptom: 'gout' is not an option",
        ),
        (
            CASES.replace("[0.5, 1.3]", "[1.3, 0.5]"),
            "truth.where: answers.where: lo (1.3) is greater",
        ),
        (CASES.replace("[0.5, 1.3]", "[0.5, 3.3]"), "outside the joint range"),
        (CASES.replace('symptom = "normal"', 'smell = "x"'), "truth.smell: not a scored question"),
        (CASES + "\n[factors]\nT_k = [0.1]\n", "a case set lists cases, not factors"),
        (CASES.replace('id = "b"', 'id = "a"'), "case id(s) a are used twice"),
    ],
)
def test_bad_case_sets_are_refused_naming_the_field(change: str, words: str) -> None:
    with pytest.raises(DesignError) as refused:
        parse_design(HEAD + change, "t.toml")
    assert words in str(refused.value)
    assert str(refused.value).startswith("t.toml")


@pytest.mark.parametrize(
    ("question", "words"),
    [
        ('id = "g"\ntype = "choice"\nprompt = "p"\noptions = ["x"]', "at least two options"),
        ('id = "g"\ntype = "choice"\nprompt = "p"\noptions = ["x", "x"]', "distinct"),
        (
            'id = "g"\ntype = "direction"\nprompt = "p"\noptions = ["up", "down"]',
            "takes no options",
        ),
        ('id = "g"\ntype = "range"\nprompt = "p"\nmin = 1.0\nmax = 0.5', "min (1.0) and max (0.5)"),
        ('id = "g"\ntype = "range"\nprompt = "p"\nmax = 3.0', "the device's joint range"),
        ('id = "g"\ntype = "smell"\nprompt = "p"', "questions.2.type"),
        ('id = "symptom"\ntype = "text"\nprompt = "p"', "question id(s) symptom are used twice"),
    ],
)
def test_bad_questions_are_refused_naming_the_field(question: str, words: str) -> None:
    with pytest.raises(DesignError) as refused:
        parse_design(HEAD + "[[questions]]\n" + question + "\n" + CASES, "t.toml")
    assert words in str(refused.value)


def test_a_mode_must_fit_the_file() -> None:
    with pytest.raises(DesignError, match="mode rating is for factorial experiments"):
        parse_design('mode = "rating"\n' + HEAD + CASES, "t.toml")
    with pytest.raises(DesignError, match=r"mode exam needs \[\[cases\]\]"):
        parse_design('mode = "exam"\n' + HEAD + "[factors]\nT_k = [0.1]\n", "t.toml")
    assert parse_design('mode = "exam"\n' + HEAD + CASES, "t.toml").spec.session_mode == "exam"


def test_without_questions_a_trial_asks_the_single_rating() -> None:
    answers = check_answers((RATING_QUESTION,), {"rating": 2.35}, PAPER_SCALE.as_scale())
    assert answers == {"rating": 2.35}
    with pytest.raises(InvalidInput, match=r"^answers\.rating: rating 2\.33 is not on"):
        check_answers((RATING_QUESTION,), {"rating": 2.33}, PAPER_SCALE.as_scale())


def test_a_range_is_right_within_its_tolerance_at_each_end() -> None:
    where = QuestionSpec(id="w", prompt="p", type="range", tolerance=0.1)
    assert is_correct(where, [0.5, 1.3], [0.58, 1.21]) is True
    assert is_correct(where, [0.5, 1.3], [0.5, 1.45]) is False
    assert is_correct(where, [0.5, 1.3], None) is False  # blank with a truth: wrong
    assert is_correct(where, None, [0.5, 1.3]) is None  # no truth: not scored
