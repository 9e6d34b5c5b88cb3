"""The preset library: every named case loads, cites its sources and fits the device."""

from __future__ import annotations

import pytest

from backend.model import render
from backend.model.render import RenderModelError
from backend.study.presets import load_preset, preset_document, preset_names

REQUIRED = (
    "crepitus-paper-best", "crepitus-flexion-mid-range", "crepitus-grinding",
    "spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
    "spasticity-mas3", "rigidity-lead-pipe", "rigidity-cogwheel", "contracture-firm",
    "contracture-hard",
)


def test_the_library_has_the_required_cases() -> None:
    assert set(REQUIRED) <= set(preset_names())


@pytest.mark.parametrize("name", REQUIRED)
def test_each_preset_cites_sources_and_fits_the_device(name: str, dt: float) -> None:
    document = preset_document(name)
    assert document["name"] == name
    assert document["description"].strip()
    assert len(document["sources"]) >= 1 and all(s.strip() for s in document["sources"])
    model = load_preset(name)
    render.validate(model, dt)
    assert render.from_dict(model.as_dict()) == model


def test_unknown_name_lists_the_available_ones() -> None:
    with pytest.raises(RenderModelError, match=r"unknown preset 'mas9' \(available: contracture"):
        load_preset("mas9")


def test_the_paper_best_preset_is_the_paper_model() -> None:
    from backend.model.params import PAPER_BEST

    assert load_preset("crepitus-paper-best") == render.from_stick_slip(PAPER_BEST)
