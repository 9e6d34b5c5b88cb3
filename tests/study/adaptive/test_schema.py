"""Adaptive design files: accepted as shipped, and every bad field named in a clear error."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from backend.study.adaptive.schema import DeviceLimits, OptimizeSpec, ThresholdSpec, parse_adaptive
from backend.study.design import load_designs
from backend.study.errors import DesignError
from tests.study.adaptive.conftest import DESIGNS, LIMITS, ROOT


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def dump(data: dict[str, object], prefix: str = "") -> str:
    """A small TOML writer for the test's edited designs (tables and arrays of tables)."""
    lines = [f"{k} = {_toml(v)}" for k, v in data.items() if not isinstance(v, dict | list)
             or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            lines.append(f"\n[{name}]")
            lines.append(dump(value, f"{name}."))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                lines.append(f"\n[[{name}]]")
                lines.append(dump(item, f"{name}."))
    return "\n".join(lines)


def load_raw(name: str) -> dict[str, object]:
    return tomllib.loads((DESIGNS / name).read_text())


def test_shipped_designs_load() -> None:
    best = parse_adaptive((DESIGNS / "adaptive_best.toml").read_text(), "best", LIMITS)
    assert isinstance(best, OptimizeSpec)
    assert best.budget == 20 and best.fixed == {"k_r": 100.0}
    paper = {"T_k": (0.1, 0.25), "T_smax": (0.5, 0.8), "J": (0.0025, 0.03)}
    for symbol, (low, high) in paper.items():
        parameter = best.parameters[symbol]
        assert parameter.lower < low and high < parameter.upper, symbol
    threshold = parse_adaptive((DESIGNS / "threshold_t_smax.toml").read_text(), "t", LIMITS)
    assert isinstance(threshold, ThresholdSpec)
    assert threshold.budget == 40 and threshold.threshold.reference == 0.65


def test_round_trip_through_the_writer() -> None:
    raw = load_raw("adaptive_best.toml")
    again = parse_adaptive(dump(raw), "rewritten", LIMITS)
    assert again == parse_adaptive((DESIGNS / "adaptive_best.toml").read_text(), "x", LIMITS)


def _edit(name: str, path: tuple[str, ...], value: object) -> str:
    raw = load_raw(name)
    node: dict[str, object] = raw
    for key in path[:-1]:
        child = node[key]
        assert isinstance(child, dict)
        node = child
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return dump(raw)


@pytest.mark.parametrize(
    ("name", "path", "value", "message"),
    [
        ("adaptive_best.toml", ("kind",), "bayes", "kind: must be 'optimize' or 'threshold'"),
        ("adaptive_best.toml", ("kind",), "grid", "kind: this is a grid design"),
        ("adaptive_best.toml", ("budget",), 0, "budget: Input should be greater than or equal"),
        ("adaptive_best.toml", ("seed",), -1, "seed: Input should be greater than or equal to 0"),
        ("adaptive_best.toml", ("parameters", "T_k", "min"), 0.5,
         "parameters.T_k: min (0.5) must be < max (0.3)"),
        ("adaptive_best.toml", ("parameters", "T_k", "max"), None,
         "parameters.T_k: a continuous parameter needs both min and max"),
        ("adaptive_best.toml", ("parameters", "J", "min"), -0.1,
         "parameters.J: scale = 'log' needs values > 0"),
        ("adaptive_best.toml", ("parameters", "T_q"), {"min": 1.0, "max": 2.0},
         "unknown model parameter 'T_q'"),
        ("adaptive_best.toml", ("fixed", "k_r"), None, "k_r are neither searched nor fixed"),
        ("adaptive_best.toml", ("fixed", "J"), 0.01, "J is both searched and fixed"),
        ("adaptive_best.toml", ("optimize", "initial_trials"), 30,
         "optimize.initial_trials (30) must not exceed budget (20)"),
        ("adaptive_best.toml", ("optimize", "acquisition"), "pi", "optimize.acquisition: Input"),
        ("adaptive_best.toml", ("optimize", "colour"), 1, "optimize.colour: unknown field"),
        ("threshold_t_smax.toml", ("threshold", "parameter"), "T_x", "unknown 'T_x'"),
        ("threshold_t_smax.toml", ("threshold", "max_difference"), -0.1,
         "threshold.max_difference: Input should be greater than 0"),
    ],
)
def test_schema_errors_name_the_field(
    name: str, path: tuple[str, ...], value: object, message: str
) -> None:
    with pytest.raises(DesignError) as caught:
        parse_adaptive(_edit(name, path, value), "edited.toml", LIMITS)
    assert str(caught.value).startswith("edited.toml: ")
    assert message in str(caught.value)


def test_torque_limit_is_checked() -> None:
    text = _edit("adaptive_best.toml", ("parameters", "T_smax", "max"), 3.0)
    with pytest.raises(DesignError, match=r"parameters\.T_smax: T_smax up to 3 N·m exceeds the "
                       r"device's torque limit 2\.8 N·m"):
        parse_adaptive(text, "edited.toml", LIMITS)
    parse_adaptive(text, "edited.toml", DeviceLimits(3.5, 0.001, 0.3))


def test_threshold_comparison_is_checked_against_the_torque_limit() -> None:
    text = _edit("threshold_t_smax.toml", ("threshold", "max_difference"), 2.5)
    with pytest.raises(DesignError, match=r"threshold\.reference/max_difference: T_smax up to "
                       r"3\.15 N·m"):
        parse_adaptive(text, "edited.toml", LIMITS)


def test_passivity_bound_is_checked() -> None:
    # b > k_r·T/2: 0.3 N·m·s/rad at 1 ms allows k_r < 600 N·m/rad; at 10 ms, k_r < 60.
    parse_adaptive(_edit("adaptive_best.toml", ("fixed", "k_r"), 599.0), "ok", LIMITS)
    with pytest.raises(DesignError, match=r"fixed\.k_r: k_r up to 100 N·m/rad is not passive .* "
                       r"accepted: k_r < 60 N·m/rad"):
        parse_adaptive((DESIGNS / "adaptive_best.toml").read_text(), "slow",
                       DeviceLimits(2.8, 0.01, 0.3))


def test_t_k_must_stay_below_t_smax_in_the_whole_box() -> None:
    text = _edit("adaptive_best.toml", ("parameters", "T_k", "max"), 0.5)
    with pytest.raises(DesignError, match=r"parameters\.T_k: T_k up to 0\.5 N·m is not below the "
                       r"smallest T_smax 0\.45 N·m"):
        parse_adaptive(text, "edited.toml", LIMITS)


def test_grid_loader_does_not_see_adaptive_designs() -> None:
    designs, errors = load_designs(ROOT / "experiments")
    assert errors == {}
    assert "crepitus_rating" in designs
    assert not {"adaptive_best", "threshold_t_smax"} & set(designs)


def test_bad_toml_is_reported(tmp_path: Path) -> None:
    with pytest.raises(DesignError, match=r"x\.toml: not valid TOML"):
        parse_adaptive("kind = ", "x.toml", LIMITS)
