"""Reading and validating the answers CSV (analysis.training.answers)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from analysis.errors import AnalysisInputError
from analysis.training.answers import (
    DIRECTION_LEVELS,
    is_answers_csv,
    load_answers,
    validate_answers,
)
from analysis.training.synthetic import Generated

from .conftest import MINIMAL_HEADER

ROW = "T1,S1,practice,c1,mas,ordinal_grade,1+,1+,1,2026-12-13T10:00:00Z,0|1|1+|2|3|4"


def _csv(tmp_path: Path, *rows: str, header: str = MINIMAL_HEADER) -> Path:
    path = tmp_path / "answers.csv"
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


def test_round_trip_through_a_csv_file(tmp_path: Path, generated: Generated) -> None:
    path = tmp_path / "class.csv"
    generated.frame.to_csv(path, index=False)
    assert is_answers_csv(path)
    answers = load_answers(path)
    assert len(answers.frame) == len(generated.frame)
    assert list(answers.questions) == ["symptom", "mas", "note"]
    assert answers.questions["mas"].levels == ("0", "1", "1+", "2", "3", "4")
    assert answers.frame["correct"].isna().sum() == int(pd.isna(generated.is_correct).sum())
    assert (answers.frame["session_index"].to_numpy()
            == generated.frame["session_index"].to_numpy()).all()


def test_a_ratings_csv_is_not_an_answers_csv(tmp_path: Path) -> None:
    path = tmp_path / "ratings.csv"
    path.write_text("participant,set,T_k,T_smax,J,k_r,rating\nP1,1,0.1,0.5,0.01,100,2\n")
    assert not is_answers_csv(path)
    assert not is_answers_csv(tmp_path)


def test_session_index_derived_from_first_answer_time(tmp_path: Path) -> None:
    rows = [
        "T1,late,practice,c1,mas,ordinal_grade,1,1,1,2026-12-14T10:00:00Z,0|1|2",
        "T1,early,practice,c1,mas,ordinal_grade,1,2,0,2026-12-13T10:00:00Z,0|1|2",
        "T1,early,practice,c2,mas,ordinal_grade,2,2,1,2026-12-13T10:05:00Z,0|1|2",
        "T2,only,exam,c1,mas,ordinal_grade,1,1,true,2026-12-20T10:00:00+01:00,0|1|2",
    ]
    frame = load_answers(_csv(tmp_path, *rows)).frame
    assert frame["session_index"].tolist() == [2, 1, 1, 1]
    assert frame["correct"].tolist() == [1.0, 0.0, 1.0, 1.0]


def test_given_session_index_is_kept(tmp_path: Path) -> None:
    header = MINIMAL_HEADER + ",session_index"
    rows = [ROW + ",7", ROW.replace("S1", "S2") + ",3"]
    assert load_answers(_csv(tmp_path, *rows, header=header)).frame[
        "session_index"].tolist() == [7, 3]


def test_direction_has_default_levels(tmp_path: Path) -> None:
    row = "T1,S1,exam,c1,dir,direction,both,flexion,0,2026-12-13T10:00:00Z,"
    assert load_answers(_csv(tmp_path, row)).questions["dir"].levels == DIRECTION_LEVELS


def test_text_and_grading_rows_are_not_scored(tmp_path: Path) -> None:
    rows = ["T1,S1,practice,c1,note,text,,a click at 40°,,2026-12-13T10:00:00Z,",
            "C1,G1,grading,c1,mas,ordinal_grade,,2,,2026-12-13T10:00:00Z,0|1|2"]
    answers = load_answers(_csv(tmp_path, *rows))
    assert answers.scored.empty
    assert len(answers.frame) == 2


@pytest.mark.parametrize(
    ("rows", "header", "message"),
    [
        ([ROW], MINIMAL_HEADER.replace(",answer_time", ",when"),
         "missing column(s) answer_time"),
        ([], MINIMAL_HEADER, "header but no rows"),
        ([ROW.replace("T1,", ",", 1)], MINIMAL_HEADER, "column participant is empty in row(s) 2"),
        ([ROW, ROW.replace("practice", "quiz")], MINIMAL_HEADER,
         "column mode holds 'quiz' in row(s) 3; accepted: practice, exam, grading"),
        ([ROW.replace("ordinal_grade", "slider")], MINIMAL_HEADER,
         "column question_type holds 'slider' in row(s) 2; accepted: choice, ordinal_grade"),
        ([ROW, ROW.replace("ordinal_grade", "choice")], MINIMAL_HEADER,
         "question 'mas' has question_type ordinal_grade in row 2 but choice in row 3"),
        ([ROW.replace(",0|1|1+|2|3|4", ",")], MINIMAL_HEADER,
         "column levels is empty for ordinal_grade question 'mas' (row(s) 2)"),
        ([ROW.replace(",0|1|1+|2|3|4", "")], MINIMAL_HEADER.replace(",levels", ""),
         "column levels is missing for ordinal_grade question 'mas'"),
        ([ROW, ROW.replace("0|1|1+|2|3|4", "0|1|1+|2|3")], MINIMAL_HEADER,
         "column levels differs between rows of question 'mas'"),
        ([ROW.replace("0|1|1+|2|3|4", "1+|1+|2")], MINIMAL_HEADER,
         "two or more distinct non-empty labels"),
        ([ROW.replace("1+,1+,1", "1+,5,0")], MINIMAL_HEADER,
         "column answer holds '5' in row(s) 2, not an option of question 'mas'; "
         "accepted: 0, 1, 1+, 2, 3, 4"),
        ([ROW.replace("1+,1+,1", "6,1+,0")], MINIMAL_HEADER,
         "column truth holds '6' in row(s) 2, not an option of question 'mas'"),
        ([ROW.replace("1+,1+,1", "1+,1+,maybe")], MINIMAL_HEADER,
         "column correct holds 'maybe' in row(s) 2; accepted: 1 or 0"),
        ([ROW.replace("1+,1+,1", "1+,2,1")], MINIMAL_HEADER,
         "column correct contradicts truth and answer in row(s) 2"),
        ([ROW.replace("1+,1+,1", ",1+,1")], MINIMAL_HEADER,
         "column correct is filled but truth is empty in row(s) 2"),
        (["T1,S1,practice,c1,note,text,,hm,0,2026-12-13T10:00:00Z,"], MINIMAL_HEADER,
         "column correct is filled for text question(s) in row(s) 2"),
        (["T1,S1,grading,c1,r,rating,,lots,,2026-12-13T10:00:00Z,"], MINIMAL_HEADER,
         "column answer holds 'lots' in row(s) 2 for rating question 'r'"),
        ([ROW.replace("2026-12-13T10:00:00Z", "yesterday")], MINIMAL_HEADER,
         "column answer_time holds 'yesterday' in row(s) 2; accepted: an ISO 8601 timestamp"),
        ([ROW + ",0"], MINIMAL_HEADER + ",session_index",
         "column session_index holds 0 in row(s) 2; accepted: whole numbers"),
        ([ROW + ",1", ROW + ",2"], MINIMAL_HEADER + ",session_index",
         "column session_index differs within one session in row(s) 2, 3"),
    ],
)
def test_bad_input_names_the_field(tmp_path: Path, rows: list[str], header: str,
                                   message: str) -> None:
    with pytest.raises(AnalysisInputError) as caught:
        load_answers(_csv(tmp_path, *rows, header=header))
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    path.write_text("")
    with pytest.raises(AnalysisInputError, match="the file is empty"):
        load_answers(path)


def test_frame_input_names_the_source(generated: Generated) -> None:
    frame = generated.frame.drop(columns=["correct"])
    with pytest.raises(AnalysisInputError, match=r"^mine: missing column\(s\) correct"):
        validate_answers(frame, source="mine")
