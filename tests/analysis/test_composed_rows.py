"""A store export that also holds symptom-library trials still gives the paper analysis: rows
without the paper's parameters (a ``model`` column beside empty T_k, T_smax, J, k_r) are left
out and counted, whatever scale they were rated on."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.errors import AnalysisInputError
from analysis.ratings import COMPOSED_REASON, validate_frame


def _row(participant: str, params: tuple[object, ...], rating: float) -> dict[str, object]:
    t_k, t_smax, j, k_r = params
    return {"participant": participant, "set": 1, "T_k": t_k, "T_smax": t_smax, "J": j,
            "k_r": k_r, "rating": rating, "status": "rated", "model": "{}"}


def test_rows_of_other_models_are_excluded_and_counted() -> None:
    frame = pd.DataFrame([
        _row("P1", (0.1, 0.8, 0.0025, 100.0), 2.5),
        _row("P1", (None, None, None, None), 4.0),  # an MAS grade, off the 1–3 scale
        _row("P2", ("", "", "", ""), 0.0),
    ])
    ratings = validate_frame(frame, "store")
    assert len(ratings.frame) == 1 and ratings.excluded == {COMPOSED_REASON: 2}
    assert ratings.participants_without_ratings == ("P2",)


def test_without_a_model_column_an_empty_parameter_is_still_an_error() -> None:
    frame = pd.DataFrame([_row("P1", (None, 0.8, 0.0025, 100.0), 2.5)]).drop(columns="model")
    with pytest.raises(AnalysisInputError, match="column T_k must be numeric"):
        validate_frame(frame, "ratings.csv")
    partial = pd.DataFrame([_row("P1", (None, 0.8, 0.0025, 100.0), 2.5)])
    with pytest.raises(AnalysisInputError, match="column T_k must be numeric"):
        validate_frame(partial, "store")
