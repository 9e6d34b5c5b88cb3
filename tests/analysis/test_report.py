from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from analysis.pipeline import DEFAULT_SEED, analyze
from analysis.ratings import Ratings
from analysis.report import write_report

from .conftest import FACTORS


def test_report_folder(tmp_path: Path, paper_like: Ratings) -> None:
    write_report(analyze(paper_like, n_resamples=200), tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_participants"] == 5
    assert summary["n_ratings"] == 270
    assert summary["factors"] == list(FACTORS)
    terms = [row["term"] for row in summary["anova"]]
    assert terms == ["T_k", "T_smax", "J", "T_k:T_smax", "T_k:J", "T_smax:J", "T_k:T_smax:J"]
    assert {row["df_resid"] for row in summary["anova"]} == {108}
    for row in summary["anova"]:
        assert set(row) >= {"term", "df", "df_resid", "F", "p", "partial_eta_sq"}
    best = summary["best"]
    assert best["params"] == summary["ranking"][0]["params"]
    assert len(summary["ranking"]) == 27
    assert set(best["participant_means"]) == {"P1", "P2", "P3", "P4", "P5"}
    assert best["mean"] == pytest.approx(sum(best["participant_means"].values()) / 5)
    assert summary["bootstrap"]["seed"] == DEFAULT_SEED
    html = (tmp_path / "report.html").read_text()
    assert len(re.findall(r'src="data:image/png;base64,', html)) == 3
    assert "http://" not in html and "https://" not in html  # self-contained
    assert "had a significant impact on the ratings (F(2, 108) = " in html
    for section in ("Repeated-measures", "mixed model", "Ordinal", "Test–retest", "Inter-rater",
                    "Sphericity"):
        assert section in html
    anova = pd.read_csv(tmp_path / "tables" / "anova.csv")
    assert anova["term"].tolist()[-1] == "Residual"
    assert (tmp_path / "figures" / "ratings_map.png").read_bytes().startswith(b"\x89PNG")


def test_unbalanced_report_names_missing_cells_and_ss_type(
    tmp_path: Path, stopped_early: Ratings
) -> None:
    summary = write_report(analyze(stopped_early, n_resamples=100), tmp_path)
    assert summary["n_participants"] == 5  # nobody dropped
    assert summary["ss_type"] == "Type II"
    assert summary["excluded_rows"] == {"status voided": 2}
    missing = {(c["participant"], c["n_ratings"]) for c in summary["incomplete_cells"]}
    assert ("P5", 0) in missing and ("P2", 1) in missing
    assert summary["repeated_measures"]["excluded_participants"] == ["P5"]
    html = (tmp_path / "report.html").read_text()
    assert "Type II sums of squares" in html
    assert "Left out of this model only" in html and "P5" in html
    assert "2 (status voided)" in html
    json.loads((tmp_path / "summary.json").read_text())  # NaN-free JSON
