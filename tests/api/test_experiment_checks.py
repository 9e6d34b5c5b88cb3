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


RIGID = """name = "rigid"
version = "1"
title = "Lead-pipe rigidity at two strengths"
[protocol]
sets = 1
method = "random"
trial_seconds = 10
[model]
preset = ["rigidity-lead-pipe"]
[factors]
"rigidity.torque" = [0.3, 1.5]
"""


def test_a_render_model_beyond_the_connected_device_is_refused_at_session_creation(
    tmp_path: Path,
) -> None:
    """The file is valid for the RE35 dummy (2.8 N·m), but this dummy's amplifier gives only
    0.5 A (about 0.93 N·m): the 1.5 N·m level is refused before any session exists, naming the
    combination and the component, and the 0.3 N·m-only file is accepted."""
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    (experiments / "rigid.toml").write_text(RIGID, encoding="utf-8")
    gentle = RIGID.replace('name = "rigid"', 'name = "gentle"').replace("[0.3, 1.5]", "[0.3]")
    (experiments / "gentle.toml").write_text(gentle, encoding="utf-8")
    profile = (REPO / "profiles" / "re35_dummy.toml").read_text(encoding="utf-8")
    weak = tmp_path / "weak.toml"
    weak.write_text(profile.replace("current_limit = 1.5", "current_limit = 0.5"), "utf-8")
    with lab_client(tmp_path, experiments_dir=experiments, device_profile=weak) as client:
        refused = client.post("/api/sessions", json={"experiment": "rigid", "participant": "P1"})
        assert refused.status_code == 422, refused.text
        detail = refused.json()["detail"]
        assert "rigidity.torque=1.5" in detail and "'rigidity'" in detail, detail
        assert client.get("/api/sessions").json() == []
        accepted = client.post("/api/sessions", json={"experiment": "gentle", "participant": "P1"})
        assert accepted.status_code == 201, accepted.text
