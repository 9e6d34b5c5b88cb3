"""Shared fixtures: generated studies (analysis.synthetic) validated into Ratings."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.ratings import Ratings, validate_frame
from analysis.synthetic import SyntheticStudy, generate

FACTORS = ("T_k", "T_smax", "J")


def ratings_of(frame: pd.DataFrame, source: str = "generated.csv") -> Ratings:
    return validate_frame(frame, source=source)


@pytest.fixture(scope="session")
def paper_like_frame() -> pd.DataFrame:
    return generate(SyntheticStudy())


@pytest.fixture
def paper_like(paper_like_frame: pd.DataFrame) -> Ratings:
    return ratings_of(paper_like_frame.copy())


@pytest.fixture
def stopped_early(paper_like_frame: pd.DataFrame) -> Ratings:
    """P5 stopped after 10 trials of set 1; P2 did only one set; P1 has two voided trials."""
    frame = paper_like_frame.copy()
    p5 = frame.index[(frame["participant"] == "P5")]
    frame = frame.drop(p5[10:])
    frame = frame[~((frame["participant"] == "P2") & (frame["set"] == 2))].copy()
    voided = frame.index[frame["participant"] == "P1"][:2]
    frame.loc[voided, "status"] = "voided"
    return ratings_of(frame.reset_index(drop=True))
