"""StickSlipParams validates on construction and names the field and rule."""

from __future__ import annotations

import math

import pytest

from backend.model.params import PAPER_BEST, StickSlipParams


def test_valid_parameters_are_kept_as_floats() -> None:
    params = StickSlipParams(
        inertia=0.01, rotary_stiffness=100, kinetic_torque=0, max_static_torque=1
    )
    assert params.rotary_stiffness == 100.0 and isinstance(params.rotary_stiffness, float)
    assert params.natural_frequency == pytest.approx(100.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"inertia": 0.0}, r"J \(inertia\) must be > 0"),
        ({"inertia": -1.0}, r"J \(inertia\) must be > 0"),
        ({"rotary_stiffness": 0.0}, r"k_r \(rotary_stiffness\) must be > 0"),
        ({"kinetic_torque": -0.1}, r"T_k \(kinetic_torque\) must be ≥ 0"),
        ({"kinetic_torque": 0.8}, r"T_k \(kinetic_torque\) must be < T_smax"),
        ({"kinetic_torque": 0.9}, r"T_k \(kinetic_torque\) must be < T_smax"),
        ({"max_static_torque": math.inf}, r"T_smax \(max_static_torque\) must be finite"),
        ({"inertia": math.nan}, r"J \(inertia\) must be finite"),
        ({"inertia": "0.01"}, r"J \(inertia\) must be a number in kg·m²"),
        ({"kinetic_torque": True}, r"T_k \(kinetic_torque\) must be a number"),
    ],
)
def test_invalid_values_name_the_field_and_rule(kwargs: dict[str, object], message: str) -> None:
    values: dict[str, object] = {
        "inertia": 0.01, "rotary_stiffness": 100.0, "kinetic_torque": 0.1, "max_static_torque": 0.8
    }
    values.update(kwargs)
    with pytest.raises(ValueError, match=message):
        StickSlipParams(**values)  # type: ignore[arg-type]


def test_symbols_round_trip() -> None:
    symbols = PAPER_BEST.as_symbols()
    assert symbols == {"J": 0.0025, "k_r": 100.0, "T_k": 0.1, "T_smax": 0.8}
    assert StickSlipParams.from_symbols(symbols) == PAPER_BEST


def test_from_symbols_lists_unknown_and_missing() -> None:
    expected = r"unknown Tk; missing T_k \(accepted: J, k_r, T_k, T_smax\)"
    with pytest.raises(ValueError, match=expected):
        StickSlipParams.from_symbols({"J": 0.01, "k_r": 100, "Tk": 0.1, "T_smax": 0.8})


def test_parameters_are_immutable() -> None:
    with pytest.raises(AttributeError):
        PAPER_BEST.inertia = 1.0  # type: ignore[misc]
