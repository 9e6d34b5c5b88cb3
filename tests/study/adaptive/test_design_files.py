"""Design files of every kind sit side by side in the experiments folder; their ``kind`` tells
the lab how to read them (grid: no kind or ``kind = "grid"``; ``optimize``; ``threshold``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from backend.study.adaptive.lab import AdaptiveDesign, is_adaptive_file, load_all_designs
from backend.study.adaptive.lab_threshold import ThresholdDesign
from backend.study.design import load_designs, parse_design
from backend.study.errors import DesignError
from tests.study.adaptive.conftest import ROOT

SHIPPED = ROOT / "experiments"


def test_the_shipped_folder_offers_the_grid_and_the_adaptive_designs_with_no_error() -> None:
    designs, errors = load_all_designs(SHIPPED)
    assert errors == {}
    assert isinstance(designs["adaptive_best"], AdaptiveDesign)
    assert isinstance(designs["adaptive_best_group"], AdaptiveDesign)
    assert designs["adaptive_best_group"].pooled
    assert isinstance(designs["threshold_t_smax"], ThresholdDesign)
    assert type(designs["crepitus_rating"]).__name__ == "ExperimentDesign"
    # the paths
    for name in ("adaptive_best", "threshold_t_smax"):
        assert Path(designs[name].source) == SHIPPED / f"{name}.toml"
        assert is_adaptive_file(SHIPPED / f"{name}.toml")
    assert not is_adaptive_file(SHIPPED / "crepitus_rating.toml")


def test_the_grid_loader_skips_adaptive_files_and_reads_kind_grid(tmp_path: Path) -> None:
    shutil.copy(SHIPPED / "adaptive_best.toml", tmp_path)
    grid = (SHIPPED / "crepitus_rating.toml").read_text(encoding="utf-8")
    (tmp_path / "stated.toml").write_text(
        'kind = "grid"\n' + grid.replace('name = "crepitus_rating"', 'name = "stated"'),
        encoding="utf-8",
    )
    designs, errors = load_designs(tmp_path)
    assert (list(designs), errors) == (["stated"], {})
    plain = parse_design(grid, "plain")
    assert designs["stated"].combinations == plain.combinations


def test_an_adaptive_folder_still_works_beside_top_level_files(tmp_path: Path) -> None:
    shutil.copy(SHIPPED / "crepitus_rating.toml", tmp_path)
    shutil.copy(SHIPPED / "threshold_t_smax.toml", tmp_path)
    (tmp_path / "adaptive").mkdir()
    shutil.copy(SHIPPED / "adaptive_best.toml", tmp_path / "adaptive")
    designs, errors = load_all_designs(tmp_path)
    assert errors == {}
    assert sorted(designs) == ["adaptive_best", "crepitus_rating", "threshold_t_smax"]
    shutil.copy(SHIPPED / "adaptive_best.toml", tmp_path)  # the same name twice
    designs, errors = load_all_designs(tmp_path)
    assert (
        "experiment names must be unique" in errors[str(tmp_path / "adaptive/adaptive_best.toml")]
    )
    assert Path(designs["adaptive_best"].source) == tmp_path / "adaptive_best.toml"


def test_an_unknown_kind_is_refused_naming_the_accepted_kinds(tmp_path: Path) -> None:
    grid = (SHIPPED / "crepitus_rating.toml").read_text(encoding="utf-8")
    path = tmp_path / "typo.toml"
    path.write_text('kind = "optimise"\n' + grid, encoding="utf-8")
    designs, errors = load_all_designs(tmp_path)
    assert designs == {}
    message = errors[str(path)]
    assert "kind: 'optimise' is not a design kind" in message
    assert "'grid'" in message and "'optimize'" in message and "'threshold'" in message


def test_reading_an_adaptive_file_as_a_grid_says_what_it_is() -> None:
    text = (SHIPPED / "adaptive_best.toml").read_text(encoding="utf-8")
    with pytest.raises(DesignError, match="an 'optimize' design is not a grid design"):
        parse_design(text, "adaptive_best.toml")
