from pathlib import Path

import pytest

from backend.model.params import StickSlipParams
from backend.study.design import load_design, load_designs, parse_design
from backend.study.errors import DesignError

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"

VALID = """
name = "tiny"
version = "1"
title = "Tiny"
[protocol]
sets = 2
method = "random"
trial_seconds = 10
[factors]
T_k = [0.1, 0.2]
T_smax = [0.5, 0.8]
[fixed]
J = 0.01
k_r = 100
[scale]
min = 1.0
max = 3.0
step = 0.05
[[scale.anchors]]
value = 1.0
text = "low"
"""


def test_paper_design_matches_section_4() -> None:
    design = load_design(EXPERIMENTS / "crepitus_rating.toml")
    assert design.spec.factors == {
        "T_k": [0.1, 0.15, 0.25],
        "T_smax": [0.5, 0.65, 0.8],
        "J": [0.0025, 0.01, 0.03],
    }
    assert design.spec.fixed == {"k_r": 100.0}
    assert len(design.combinations) == 27
    assert len(set(design.combinations)) == 27
    assert design.sets == 2
    assert design.trial_count == 54
    assert design.spec.protocol.method == "random"
    assert design.spec.protocol.trial_seconds == 60.0
    assert design.spec.protocol.early_end is True
    assert (design.scale.minimum, design.scale.maximum, design.scale.step) == (1.0, 3.0, 0.05)
    anchors = {a.value: a.text for a in design.scale.anchors}
    assert anchors[3.0].startswith("I have treated patients with symptoms similar")
    assert anchors[2.0] == "The simulated resistance is partly similar to that of real crepitus"
    assert anchors[1.0] == "The simulated resistance is not at all similar to that of crepitus"
    reference = StickSlipParams.from_symbols({"T_k": 0.15, "T_smax": 0.65, "J": 0.01, "k_r": 100})
    assert reference in design.combinations


def test_wide_design_varies_four_factors_with_unequal_levels() -> None:
    design = load_design(EXPERIMENTS / "crepitus_wide.toml")
    assert set(design.spec.factors) == {"T_k", "T_smax", "J", "k_r"}
    assert max(design.spec.factors["T_smax"]) == 1.0
    assert len(design.combinations) == 4 * 2 * 2 * 2
    assert {c.rotary_stiffness for c in design.combinations} == {100.0, 150.0}


def test_repository_experiments_all_load() -> None:
    designs, errors = load_designs(EXPERIMENTS)
    assert errors == {}
    assert set(designs) >= {"crepitus_rating", "crepitus_wide"}


def test_minimal_file_loads_with_defaults() -> None:
    design = parse_design(VALID, "tiny.toml")
    assert len(design.combinations) == 4
    assert design.spec.protocol.interrupted == "append"
    assert design.spec.protocol.forbid_boundary_repeat is False


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        (
            "T_smax = [0.5, 0.8]",
            "T_smax = [0.15, 0.8]",
            "combination (J=0.01, k_r=100.0, T_k=0.2, T_smax=0.15)",
        ),
        ("T_smax = [0.5, 0.8]", "T_smax = [0.5, 0.8]\nT_x = [1.0]", "unknown factor 'T_x'"),
        ("k_r = 100", "", "k_r are neither a factor nor fixed"),
        ("J = 0.01", "J = 0.01\nT_k = 0.1", "T_k is both a factor and fixed"),
        ('method = "random"', 'method = "sequential"', "protocol.method"),
        ("sets = 2", "sets = 0", "protocol.sets"),
        ("trial_seconds = 10", "trial_seconds = -1", "protocol.trial_seconds"),
        ("step = 0.05", "step = 0.07", "whole number"),
        ("value = 1.0", "value = 1.02", "anchor value 1.02 must lie on the scale"),
        ("T_k = [0.1, 0.2]", "T_k = [0.1, 0.1]", "repeated levels"),
        ("T_k = [0.1, 0.2]", "T_k = []", "at least one level"),
        ('title = "Tiny"', 'title = "Tiny"\ncolour = "red"', "colour: unknown field"),
        ('name = "tiny"', 'name = "Tiny Name"', "name: String should match pattern"),
        ("[factors]", "[factors", "not valid TOML"),
        ("J = 0.01", "J = -0.01", "J (inertia) must be > 0"),
    ],
)
def test_invalid_files_name_file_field_and_rule(old: str, new: str, words: str) -> None:
    assert old in VALID
    with pytest.raises(DesignError) as error:
        parse_design(VALID.replace(old, new, 1), "broken.toml")
    message = str(error.value)
    assert message.startswith("broken.toml: ")
    assert words in message


def test_missing_file_is_a_design_error(tmp_path: Path) -> None:
    with pytest.raises(DesignError, match="cannot read"):
        load_design(tmp_path / "absent.toml")


def test_load_designs_reports_bad_and_duplicate_files(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text(VALID)
    (tmp_path / "b.toml").write_text(VALID)
    (tmp_path / "c.toml").write_text("name = 3")
    designs, errors = load_designs(tmp_path)
    assert list(designs) == ["tiny"]
    assert "already used" in errors[str(tmp_path / "b.toml")]
    assert "invalid experiment" in errors[str(tmp_path / "c.toml")]


def test_design_round_trips_through_its_json_snapshot() -> None:
    design = load_design(EXPERIMENTS / "crepitus_rating.toml")
    again = type(design).from_json(design.to_json(), "snapshot")
    assert again.combinations == design.combinations
    assert again.scale == design.scale
