"""Experiment files checked against the device and bounded in size; invalid ones listed with
their error, not silently left out (issue 9, items 12a and 13)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from backend.study.design import MAX_TRIALS, parse_design
from backend.study.errors import DesignError
from tests.utils.factories import REPO, lab_client

PAPER = (REPO / "experiments" / "crepitus_rating.toml").read_text(encoding="utf-8")


def _experiments(folder: Path) -> Path:
    folder.mkdir()
    (folder / "crepitus_rating.toml").write_text(PAPER, encoding="utf-8")
    strong = PAPER.replace('name = "crepitus_rating"', 'name = "too_strong"')
    strong = strong.replace("T_smax = [0.5, 0.65, 0.8]", "T_smax = [0.5, 0.8, 50.0]")
    (folder / "too_strong.toml").write_text(strong, encoding="utf-8")
    (folder / "broken.toml").write_text("name = [unclosed", encoding="utf-8")
    return folder


def test_a_torque_beyond_the_device_is_refused_naming_the_field(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    experiments = _experiments(tmp_path / "experiments")
    with caplog.at_level(logging.WARNING), lab_client(
        tmp_path, experiments_dir=experiments
    ) as client:
        body = {"experiment": "too_strong", "participant": "P1"}
        refused = client.post("/api/sessions", json=body)
        assert refused.status_code == 422, refused.text
        detail = refused.json()["detail"]
        assert "factors.T_smax" in detail and "50 N·m" in detail
        assert "torque limit is 2.8" in detail  # 1.5 A × 0.0302 N·m/A × 86 × 0.72
        assert client.get("/api/sessions").json() == []
        listed = {e["name"]: e for e in client.get("/api/experiments").json()}
        assert listed["crepitus_rating"]["valid"] is True
        assert listed["crepitus_rating"]["trial_count"] == 54
        assert listed["too_strong"]["valid"] is False
        assert "factors.T_smax" in listed["too_strong"]["error"]
        assert listed["broken"]["valid"] is False
        assert "not valid TOML" in listed["broken"]["error"]
        ok = client.post("/api/sessions", json={**body, "experiment": "crepitus_rating"})
        assert ok.status_code == 201
    logged = caplog.text
    assert "too_strong" in logged and "broken" in logged  # at start-up


@pytest.mark.timeout(5)  # building the trial list first took minutes and 2.6 GB
def test_a_huge_design_fails_fast_before_its_trials_are_built() -> None:
    levels = {
        "T_k": [round(0.001 * i, 4) for i in range(1, 41)],
        "T_smax": [round(0.5 + 0.01 * i, 4) for i in range(40)],
        "J": [round(0.001 * i, 4) for i in range(1, 41)],
        "k_r": [float(50 + i) for i in range(100)],
    }
    text = PAPER.split("[factors]")[0] + "[factors]\n"
    text += "".join(f"{name} = {values}\n" for name, values in levels.items())
    text += "[scale]" + PAPER.split("[scale]", 1)[1]
    text = text.replace("sets = 2", "sets = 1")
    with pytest.raises(DesignError, match=r"6400000 trials; at most 10000") as refused:
        parse_design(text, "huge.toml")
    assert "40 (T_k) × 40 (T_smax) × 40 (J) × 100 (k_r)" in str(refused.value)
    assert MAX_TRIALS == 10_000
