"""Experiment files that name a render model: presets and inline components, component
parameters and presets as factors, every combination validated at load with clear errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from backend.model import render
from backend.model.components.crepitus import CrepitusParams
from backend.model.params import PAPER_BEST
from backend.study.design import ExperimentDesign, parse_design
from backend.study.errors import DesignError
from backend.study.presets import PRESETS_DIR, load_preset
from backend.study.trials import build_trial_list

HEAD = """
name = "models"
version = "1"
title = "Models"
[protocol]
sets = 3
method = "random"
trial_seconds = 10
"""

COMPOSED = HEAD + """
[model]
preset = ["crepitus-flexion-mid-range", "rigidity-lead-pipe"]
[factors]
"crepitus.T_k" = [0.1, 0.2]
"rigidity.torque" = [0.3, 0.6, 0.8]
[fixed]
"crepitus.J" = 0.01
"""

MAS = HEAD + """
[factors]
preset = ["spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
          "spasticity-mas3"]
"""

INLINE = HEAD + """
[model]
[[model.component]]
kind = "crepitus"
window = [0.4, 1.2]
direction = "flexion"
[[model.component]]
kind = "roughness"
[factors]
"crepitus.direction" = ["flexion", "extension"]
"crepitus.window" = [[0.4, 1.2], [0.2, 0.8]]
"roughness.seed" = [1, 2]
"""

SPASTICITY = ("spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
              "spasticity-mas3")


def test_component_parameters_are_factors_of_a_composed_preset_model() -> None:
    design = parse_design(COMPOSED, "composed.toml")
    assert len(design.models) == len(design.levels) == len(design.combinations) == 6
    assert design.trial_count == 18
    first = design.models[0]
    assert first.names == ("crepitus", "rigidity")
    assert design.levels[0] == {"crepitus.T_k": 0.1, "rigidity.torque": 0.3}
    base = load_preset("crepitus-flexion-mid-range").components[0].params
    for model, levels in zip(design.models, design.levels, strict=True):
        crepitus, rigidity = (c.params for c in model.components)
        assert crepitus.model.kinetic_torque == levels["crepitus.T_k"]
        assert crepitus.model.inertia == 0.01  # fixed
        assert crepitus.window == base.window and crepitus.direction == "flexion"
        assert rigidity.torque == levels["rigidity.torque"]
    assert design.combinations == (None,) * 6  # no combination is the paper's model


def test_words_lists_and_integers_are_levels_too() -> None:
    design = parse_design(INLINE, "inline.toml")
    assert len(design.models) == 8
    seen = {
        (c.params.direction, c.params.window, r.params.seed)
        for c, r in (m.components for m in design.models)
    }
    assert len(seen) == 8
    assert {s[2] for s in seen} == {1, 2}


def test_a_nested_parameter_is_a_factor() -> None:
    text = HEAD + """
[model]
[[model.component]]
kind = "crepitus"
[factors]
"crepitus.extension.T_smax" = [0.5, 0.9]
"""
    design = parse_design(text, "nested.toml")
    params = [m.components[0].params for m in design.models]
    assert all(isinstance(p, CrepitusParams) for p in params)
    assert [p.extension.max_static_torque for p in params] == [0.5, 0.9]
    assert all(p.model == PAPER_BEST for p in params)  # flexion keeps the defaults


def test_a_preset_factor_over_the_five_spasticity_grades_loads_and_plans_trials() -> None:
    design = parse_design(MAS, "mas.toml")
    assert [m.name for m in design.models] == list(SPASTICITY)
    assert [m == load_preset(n) for m, n in zip(design.models, SPASTICITY, strict=True)] == [
        True
    ] * 5
    trials = build_trial_list(design, seed=7)
    assert len(trials) == 15
    for set_number in (1, 2, 3):
        names = [t.model.name for t in trials if t.set_number == set_number]
        assert sorted(names) == sorted(SPASTICITY)  # each set presents every grade once
    assert [t.model.name for t in trials] != list(SPASTICITY) * 3  # in random order
    assert all(t.params is None for t in trials)


def test_a_crepitus_only_model_keeps_its_paper_parameters_for_the_anova() -> None:
    text = HEAD + """
[model]
preset = "crepitus-paper-best"
[factors]
"crepitus.T_smax" = [0.5, 0.8]
"""
    design = parse_design(text, "paper.toml")
    assert [p.max_static_torque for p in design.combinations if p is not None] == [0.5, 0.8]
    assert [render.paper_params(m) for m in design.models] == list(design.combinations)
    assert all(m.name == "crepitus-paper-best" for m in design.models)


def test_the_snapshot_keeps_the_presets_so_later_edits_do_not_change_a_session(
    tmp_path: Path,
) -> None:
    presets = tmp_path / "presets"
    shutil.copytree(PRESETS_DIR, presets)
    design = parse_design(COMPOSED, "composed.toml", presets_dir=presets)
    assert set(design.spec.presets) == {"crepitus-flexion-mid-range", "rigidity-lead-pipe"}
    text = design.to_json()
    (presets / "rigidity-lead-pipe.toml").write_text("broken = [")
    again = ExperimentDesign.from_json(text, "snapshot")
    assert again.models == design.models and again.levels == design.levels


def test_a_file_may_define_its_own_preset() -> None:
    text = HEAD + """
[presets.soft-stop]
[[presets.soft-stop.component]]
kind = "contracture"
limit_angle = 1.0
end_feel = "soft"
[factors]
preset = ["soft-stop", "contracture-hard"]
"""
    design = parse_design(text, "own.toml")
    assert [m.name for m in design.models] == ["soft-stop", "contracture-hard"]
    assert design.models[0].components[0].kind == "contracture"


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        (
            '"rigidity.torque"',
            '"rigidty.torque"',
            "composed.toml: factors.rigidty.torque: the model has no component 'rigidty' "
            "(its components: crepitus, rigidity)",
        ),
        (
            '"rigidity.torque"',
            '"rigidity.torqe"',
            "combination (crepitus.T_k=0.1, rigidity.torqe=0.3) is not a valid render model: "
            "component 2 (rigidity): rigidity: unknown parameter torqe (accepted: torque",
        ),
        (
            '"crepitus.T_k" = [0.1, 0.2]',
            '"crepitus.T_k" = [0.1, 0.9]',
            "combination (crepitus.T_k=0.9, rigidity.torque=0.3) is not a valid render model: "
            "component 1 (crepitus): crepitus: T_k (kinetic_torque) must be < T_smax",
        ),
        (
            "[0.3, 0.6, 0.8]",
            "[0.3, 2.5]",
            "combination (crepitus.T_k=0.1, rigidity.torque=2.5) cannot be rendered safely on "
            "the default device at 1000 Hz: render model: the components' peak torques sum",
        ),
        (
            '"crepitus.T_k"',
            "T_k",
            "T_k: with a [model] or a preset factor, name the component: e.g. 'crepitus.T_k'",
        ),
        (
            '"crepitus.J" = 0.01',
            'preset = "rigidity-lead-pipe"',
            "fixed preset: name the model's preset in [model]",
        ),
        (
            '"rigidity-lead-pipe"]',
            '"rigidity-lead-pip"]',
            "composed.toml: model.preset: unknown preset 'rigidity-lead-pip' (available: "
            "contracture-firm",
        ),
        ('"crepitus.J" = 0.01', '"crepitus.name" = "x"', "a component's name cannot be a factor"),
        (
            '"crepitus.J" = 0.01',
            '"crepitus.J" = 0.01\n"crepitus.T_k" = 0.1',
            "crepitus.T_k is both a factor and fixed",
        ),
        ("[0.3, 0.6, 0.8]", "[0.3, 0.3]", "factor rigidity.torque has repeated levels"),
        ('"crepitus.T_k"', '"crepitus T_k"', "unknown factor 'crepitus T_k'; accepted: the"),
        (
            'preset = ["crepitus-flexion-mid-range", "rigidity-lead-pipe"]',
            "",
            "model: a [model] needs a preset",
        ),
    ],
)
def test_model_files_with_errors_name_file_field_and_rule(
    old: str, new: str, words: str
) -> None:
    assert old in COMPOSED
    with pytest.raises(DesignError) as error:
        parse_design(COMPOSED.replace(old, new, 1), "composed.toml")
    message = str(error.value)
    assert message.startswith("composed.toml: ")
    assert words in message


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (
            MAS.replace('"spasticity-mas3"', '"spasticity-mas4"'),
            "factors.preset: unknown preset 'spasticity-mas4' (available:",
        ),
        (
            MAS + '[model]\npreset = "rigidity-lead-pipe"\n',
            "a preset factor gives each combination its whole model; leave out [model]",
        ),
        (
            HEAD + '[factors]\n"crepitus.T_k" = [0.1]\n',
            "crepitus.T_k: component parameters need a [model]",
        ),
        (MAS.replace('"spasticity-mas0"', "1.0"), "factor preset levels must be preset names"),
        (
            HEAD + '[factors]\npreset = ["crepitus-paper-best"]\n"spasticity.catch" = [0.1]\n',
            "factors.spasticity.catch: the model has no component 'spasticity' (its "
            "components: crepitus)",
        ),
    ],
)
def test_preset_factor_errors_are_clear(text: str, words: str) -> None:
    with pytest.raises(DesignError) as error:
        parse_design(text, "mas.toml")
    assert str(error.value).startswith("mas.toml: ")
    assert words in str(error.value)
