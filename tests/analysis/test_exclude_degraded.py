"""``--exclude-degraded``: trials flagged for a degraded link are left out, and counted."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from analysis.errors import AnalysisInputError
from analysis.ratings import DEGRADED_REASON, load_ratings, validate_frame
from backend.cli import main
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, make_columns


def _quality(degraded: bool) -> dict[str, float]:
    return {
        "ticks": 1000, "new_sample_fraction": 0.68 if degraded else 0.97,
        "longest_gap_ms": 22.0 if degraded else 2.0, "bad_frames": 40 if degraded else 0,
        "crc_errors": 35 if degraded else 0, "saturated_ticks": 0, "degraded": int(degraded),
    }  # fmt: skip


@pytest.fixture(scope="module")
def data_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three participants, every trial rated; every 9th trial's link was degraded (18 in all)."""
    folder = tmp_path_factory.mktemp("degraded")
    service = SessionService(folder / DB_FILENAME, EXPERIMENTS)
    try:
        for number, participant in enumerate(("D1", "D2", "D3")):
            sid = service.create_session("crepitus_rating", participant, "experimenter",
                                         seed=number).session_id
            for index in range(54):
                trial = service.start_trial(sid, "experimenter")
                service.end_trial(sid, "system", trace=make_columns(5),
                                  quality=_quality(index % 9 == 0))
                value = 1.0 + ((index * 7 + number) % 41) * 0.05
                service.submit_rating(sid, trial.trial_id, value, f"{sid}-{index}", "participant")
    finally:
        service.close()
    return folder


def test_store_rows_carry_the_flag_and_only_flagged_trials_are_excluded(
    data_folder: Path,
) -> None:
    every = load_ratings(data_folder)
    kept = load_ratings(data_folder, exclude_degraded=True)
    assert every.degraded_excluded is None and DEGRADED_REASON not in every.excluded
    assert len(every.frame) == 162
    assert kept.degraded_excluded == 18
    assert kept.excluded[DEGRADED_REASON] == 18
    assert len(kept.frame) == 162 - 18


def test_the_exported_csv_gives_the_same_exclusion(data_folder: Path, tmp_path: Path) -> None:
    assert main(["export", "--data", str(data_folder), "--out", str(tmp_path)]) == 0
    first = sorted(tmp_path.glob("D1_*.csv"))[0]
    frame = pd.read_csv(first)
    assert set(frame["degraded"].astype(str).str.lower()) == {"true", "false"}
    assert frame["link_quality"].min() == pytest.approx(0.68)
    assert load_ratings(first, exclude_degraded=True).degraded_excluded == 6


def test_the_report_says_how_many_were_excluded(data_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert main(["analyze", str(data_folder), "--out", str(out), "--resamples", "20",
                 "--exclude-degraded"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["degraded_trials_excluded"] == 18
    assert summary["n_ratings"] == 162 - 18
    html = (out / "report.html").read_text()
    assert "18 excluded" in html and "--exclude-degraded" in html


def test_a_table_without_the_flag_is_refused_only_when_excluding_by_it(
    paper_like_frame: pd.DataFrame,
) -> None:
    validate_frame(paper_like_frame, "plain.csv")  # fine without the option
    with pytest.raises(AnalysisInputError, match="needs a 'degraded' column"):
        validate_frame(paper_like_frame, "plain.csv", exclude_degraded=True)
    bad = paper_like_frame.assign(degraded="maybe")
    with pytest.raises(AnalysisInputError, match="accepted: true, false or empty"):
        validate_frame(bad, "bad.csv", exclude_degraded=True)
