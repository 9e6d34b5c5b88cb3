from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from analysis.errors import AnalysisInputError
from analysis.ratings import Ratings, combine, load_ratings


def _write(tmp_path: Path, frame: pd.DataFrame, name: str = "r.csv") -> Path:
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def test_reads_the_export_columns(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    ratings = load_ratings(_write(tmp_path, paper_like_frame))
    assert len(ratings.frame) == 270
    assert ratings.participants == ["P1", "P2", "P3", "P4", "P5"]
    assert ratings.frame["rating"].tolist() == paper_like_frame["rating"].tolist()
    assert ratings.excluded == {}


def test_only_rated_rows_count_and_exclusions_are_counted(
    tmp_path: Path, paper_like_frame: pd.DataFrame
) -> None:
    frame = paper_like_frame.copy()
    frame.loc[[0, 1, 2], "status"] = "voided"
    frame.loc[3, "status"] = "interrupted"
    frame.loc[[0, 3], "rating"] = None
    frame.loc[4, "rating"] = None  # "rated" yet blank
    ratings = load_ratings(_write(tmp_path, frame))
    assert len(ratings.frame) == 270 - 5
    assert ratings.excluded == {"status voided": 3, "status interrupted": 1, "no rating": 1}
    assert ratings.n_rows_read == 270


def test_participant_without_any_rating_is_listed(
    tmp_path: Path, paper_like_frame: pd.DataFrame
) -> None:
    frame = paper_like_frame.copy()
    frame.loc[frame["participant"] == "P3", "status"] = "voided"
    ratings = load_ratings(_write(tmp_path, frame))
    assert ratings.participants_without_ratings == ("P3",)
    assert "P3" not in ratings.participants


def test_missing_columns_are_named(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    path = _write(tmp_path, paper_like_frame.drop(columns=["J", "rating"]))
    with pytest.raises(AnalysisInputError, match=r"missing column\(s\) J, rating"):
        load_ratings(path)


def test_rating_out_of_range_names_the_row(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    frame = paper_like_frame.copy()
    frame.loc[6, "rating"] = 3.5
    with pytest.raises(AnalysisInputError, match=r"out of range in row\(s\) 8 .*1 to 3"):
        load_ratings(_write(tmp_path, frame))


def test_non_numeric_rating(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    frame = paper_like_frame.astype({"rating": object})
    frame.loc[0, "rating"] = "good"
    with pytest.raises(AnalysisInputError, match=r"non-numeric value\(s\) in row\(s\) 2"):
        load_ratings(_write(tmp_path, frame))


def test_non_numeric_factor(tmp_path: Path, paper_like_frame: pd.DataFrame) -> None:
    frame = paper_like_frame.astype({"T_smax": object})
    frame.loc[1, "T_smax"] = "high"
    with pytest.raises(AnalysisInputError, match=r"column T_smax must be numeric; row\(s\) 3"):
        load_ratings(_write(tmp_path, frame))


def test_empty_file_and_header_only(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(AnalysisInputError, match="the file is empty"):
        load_ratings(empty)
    header = tmp_path / "header.csv"
    header.write_text("participant,set,T_k,T_smax,J,k_r,rating\n")
    with pytest.raises(AnalysisInputError, match="no rows"):
        load_ratings(header)


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(AnalysisInputError, match="no such file"):
        load_ratings(tmp_path / "nope.csv")


def test_combine_keeps_every_input(paper_like: Ratings) -> None:
    frame = paper_like.frame
    parts = [Ratings(frame[frame["participant"] == p], p, 54) for p in paper_like.participants]
    combined = combine(parts, "all")
    assert combined.participants == paper_like.participants
    assert combined.n_rows_read == 270
