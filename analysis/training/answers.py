"""Reading and validating the answers CSV: one row per answer a trainee or clinician gave.

The contract (docs/analysis.md, "Training"): the columns in ``REQUIRED_COLUMNS``, optionally
``levels`` (the ordered options of a choice or ordinal question, ``|``-separated, e.g.
``0|1|1+|2|3|4``), ``session_index`` (1, 2, ... per participant; derived from the order of
the sessions' first ``answer_time`` when absent) and any case parameters or session constants
(kept as they are). ``correct`` is 1/0 (or true/false), blank when the answer is not scored;
``answer_time`` is an ISO 8601 timestamp.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from analysis.errors import AnalysisInputError
from analysis.ratings import _examples, _row_numbers

REQUIRED_COLUMNS: Final = ("participant", "session_id", "mode", "case", "question",
                           "question_type", "truth", "answer", "correct", "answer_time")
MODES: Final = ("practice", "exam", "grading")
TRAINEE_MODES: Final = ("practice", "exam")
QUESTION_TYPES: Final = ("choice", "ordinal_grade", "range", "direction", "rating", "text")
#: Question types whose answers are one of a known list of labels.
CATEGORICAL_TYPES: Final = ("choice", "ordinal_grade", "direction")
DIRECTION_LEVELS: Final = ("flexion", "extension", "both")
LEVEL_SEPARATOR: Final = "|"
#: Columns whose presence marks a file as an answers CSV rather than a ratings CSV.
MARKER_COLUMNS: Final = frozenset({"question", "question_type", "answer"})
_TRUE: Final = frozenset({"1", "1.0", "true", "yes"})
_FALSE: Final = frozenset({"0", "0.0", "false", "no"})
#: First characters the export neutralises with a quote (backend.store.files.FORMULA_STARTS).
_FORMULA: Final = ("=", "+", "-", "@", "\t", "\r")
_TEXT_COLUMNS: Final = ("participant", "session_id", "mode", "case", "question",
                        "question_type", "truth", "answer", "correct", "answer_time", "levels")


@dataclass(frozen=True)
class Question:
    """One question as the answers declare it.

    Attributes:
        question: its id (the ``question`` column).
        question_type: one of ``QUESTION_TYPES``.
        levels: the options in order (categorical types), else empty.
    """

    question: str
    question_type: str
    levels: tuple[str, ...] = ()


@dataclass(frozen=True)
class Answers:
    """Validated answers.

    Attributes:
        frame: one row per answer; ``participant, session_id, mode, case, question,
            question_type, truth, answer`` as stripped text (blank = ``""``), ``correct`` as
            float 1.0/0.0 or NaN when not scored, ``answer_time`` as UTC timestamps,
            ``session_index`` as int (1 = the participant's first session), plus every
            other input column unchanged.
        questions: question id → its declaration, in first-seen order.
        source: where the rows came from, for the report.
        n_rows_read: rows in the input.
    """

    frame: pd.DataFrame
    questions: Mapping[str, Question]
    source: str
    n_rows_read: int

    @property
    def scored(self) -> pd.DataFrame:
        """Rows with a ``correct`` value."""
        return self.frame[self.frame["correct"].notna()]


def is_answers_csv(path: Path) -> bool:
    """True when ``path`` is a CSV whose header has the answers' marker columns."""
    if path.is_dir() or path.suffix.lower() != ".csv" or not path.is_file():
        return False
    try:
        header = pd.read_csv(path, nrows=0, skipinitialspace=True)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError):
        return False
    return {str(c).strip() for c in header.columns} >= MARKER_COLUMNS


def load_answers(path: Path) -> Answers:
    """Read an answers CSV.

    Raises:
        AnalysisInputError: the file is missing, unreadable, or its rows break the contract.
    """
    if not path.is_file():
        raise AnalysisInputError(f"{path}: no such file (expected an answers CSV)")
    try:
        frame = pd.read_csv(path, dtype={c: str for c in _TEXT_COLUMNS}, keep_default_na=False,
                            skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise AnalysisInputError(f"{path}: the file is empty (expected an answers CSV with a "
                                 f"header row: {', '.join(REQUIRED_COLUMNS)})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise AnalysisInputError(f"{path}: not a readable CSV file ({first_line})") from None
    return validate_answers(unquoted(frame), source=str(path))


def load_many(paths: Sequence[Path]) -> Answers:
    """Read several answers CSVs (e.g. one export per session) as one table.

    Each file is validated on its own first, so an error names the file and its row.
    """
    frames = []
    for path in paths:
        load_answers(path)
        frames.append(unquoted(pd.read_csv(path, dtype={c: str for c in _TEXT_COLUMNS},
                                           keep_default_na=False, skipinitialspace=True)))
    if len(frames) == 1:
        return load_answers(paths[0])
    return validate_answers(pd.concat(frames, ignore_index=True),
                            source=f"{len(frames)} answers files combined")


def unquoted(frame: pd.DataFrame) -> pd.DataFrame:
    """The text columns as the store holds them: the export puts a single quote before text
    that begins like a spreadsheet formula (``= + - @``, tab, CR; ``backend.store.files.
    csv_cell``), e.g. the range ``'-0.35|2.4``; it is taken off again here."""
    for column in _TEXT_COLUMNS:
        if column in frame:
            frame[column] = frame[column].map(
                lambda v: v[1:] if isinstance(v, str) and v[:1] == "'" and v[1:2] in _FORMULA
                else v
            )  # fmt: skip
    return frame


def load_store_answers(paths: Sequence[Path]) -> Answers | None:
    """The answers of every training session in these data folders or databases (the rows of
    ``backend.store.public.read_answers``, the same contract as the CSV) as one table, or None
    if they hold no answers."""
    from backend.store.public import read_answers

    rows = [row for path in paths for row in read_answers(path)]
    if not rows:
        return None
    frame = pd.DataFrame(rows, dtype=object)  # None stays None, not NaN
    for column in _TEXT_COLUMNS:
        if column in frame:
            frame[column] = frame[column].map(lambda v: "" if v is None else str(v))
    source = str(paths[0]) if len(paths) == 1 else f"{len(paths)} data folders combined"
    return validate_answers(frame, source=source)


def validate_answers(frame: pd.DataFrame, source: str) -> Answers:
    """Check the contract and return the answers ready for analysis.

    Raises:
        AnalysisInputError: a missing column, no rows, a blank identifier, an unknown mode or
            question type, a question declared two ways, missing or inconsistent levels, a
            truth or answer that is not an option, a ``correct`` that is not 1/0 or contradicts
            truth and answer, an unreadable ``answer_time`` or a bad ``session_index``.
    """
    frame = frame.rename(columns=lambda name: str(name).strip()).reset_index(drop=True)
    missing = [name for name in REQUIRED_COLUMNS if name not in frame.columns]
    if missing:
        raise AnalysisInputError(
            f"{source}: missing column(s) {', '.join(missing)}; an answers table needs "
            f"{', '.join(REQUIRED_COLUMNS)}"
        )
    if frame.empty:
        raise AnalysisInputError(f"{source}: the table has a header but no rows")
    out = frame.copy()
    for name in (*REQUIRED_COLUMNS[:-2], *(("levels",) if "levels" in frame.columns else ())):
        out[name] = _text(frame[name])
    for name in ("participant", "session_id", "case", "question"):
        _require_filled(out, name, source)
    out["mode"] = out["mode"].str.lower()
    out["question_type"] = out["question_type"].str.lower()
    _require_member(out, "mode", MODES, source)
    _require_member(out, "question_type", QUESTION_TYPES, source)
    questions = _questions(out, source)
    _check_options(out, questions, source)
    out["correct"] = _correct(out, frame["correct"], source)
    out["answer_time"] = _timestamps(frame["answer_time"], source)
    out["session_index"] = _session_index(out, source)
    return Answers(out, questions, source, len(frame))


def _text(column: pd.Series) -> pd.Series:
    return column.astype("string").fillna("").str.strip().astype(object)


def _require_filled(frame: pd.DataFrame, name: str, source: str) -> None:
    blank = frame[name] == ""
    if bool(blank.any()):
        raise AnalysisInputError(f"{source}: column {name} is empty in row(s) "
                                 f"{_row_numbers(blank)}; every answer needs a {name}")


def _require_member(frame: pd.DataFrame, name: str, accepted: Sequence[str], source: str) -> None:
    bad = ~frame[name].isin(accepted)
    if bool(bad.any()):
        raise AnalysisInputError(
            f"{source}: column {name} holds {_examples(frame[name][bad])} in row(s) "
            f"{_row_numbers(bad)}; accepted: {', '.join(accepted)}"
        )


def _questions(frame: pd.DataFrame, source: str) -> dict[str, Question]:
    has_levels = "levels" in frame.columns
    questions: dict[str, Question] = {}
    for question, rows in frame.groupby("question", sort=False):
        types = rows["question_type"].unique()
        if len(types) > 1:
            raise AnalysisInputError(
                f"{source}: question {question!r} has question_type {types[0]} in row "
                f"{rows.index[0] + 2} but {types[1]} in row "
                f"{rows.index[rows['question_type'] == types[1]][0] + 2}; a question has one type"
            )
        kind = str(types[0])
        levels: tuple[str, ...] = ()
        if kind in CATEGORICAL_TYPES:
            declared = rows["levels"].unique() if has_levels else np.array([""])
            if kind == "direction" and set(declared) <= {""}:
                declared = np.array([LEVEL_SEPARATOR.join(DIRECTION_LEVELS)])
            filled = [d for d in declared if d]
            if len(filled) != len(declared) or not filled:
                blank = (frame["question"] == question) & (_levels_of(frame) == "")
                raise AnalysisInputError(
                    f"{source}: column levels is {'empty' if has_levels else 'missing'} for "
                    f"{kind} question {question!r} (row(s) {_row_numbers(blank)}); give its "
                    f"options in order, e.g. 0{LEVEL_SEPARATOR}1{LEVEL_SEPARATOR}1+"
                )
            if len(filled) > 1:
                raise AnalysisInputError(
                    f"{source}: column levels differs between rows of question {question!r} "
                    f"({_examples(pd.Series(filled))}); a question has one list of options"
                )
            levels = tuple(label.strip() for label in str(filled[0]).split(LEVEL_SEPARATOR))
            if len(levels) < 2 or "" in levels or len(set(levels)) != len(levels):
                raise AnalysisInputError(
                    f"{source}: column levels of question {question!r} is {filled[0]!r}; "
                    f"accepted: two or more distinct non-empty labels separated by "
                    f"{LEVEL_SEPARATOR!r}"
                )
        questions[str(question)] = Question(str(question), kind, levels)
    return questions


def _levels_of(frame: pd.DataFrame) -> pd.Series:
    if "levels" in frame.columns:
        return frame["levels"]
    return pd.Series("", index=frame.index)


def _check_options(frame: pd.DataFrame, questions: Mapping[str, Question], source: str) -> None:
    for question in questions.values():
        if question.question_type == "rating":
            rows = (frame["question"] == question.question) & (frame["answer"] != "")
            value = pd.to_numeric(frame["answer"].where(rows), errors="coerce")
            bad = rows & value.isna()
            if bool(bad.any()):
                raise AnalysisInputError(
                    f"{source}: column answer holds {_examples(frame['answer'][bad])} in row(s) "
                    f"{_row_numbers(bad)} for rating question {question.question!r}; accepted: "
                    "a number (or empty)"
                )
        if not question.levels:
            continue
        rows = frame["question"] == question.question
        for name in ("truth", "answer"):
            bad = rows & (frame[name] != "") & ~frame[name].isin(question.levels)
            if bool(bad.any()):
                raise AnalysisInputError(
                    f"{source}: column {name} holds {_examples(frame[name][bad])} in row(s) "
                    f"{_row_numbers(bad)}, not an option of question {question.question!r}; "
                    f"accepted: {', '.join(question.levels)} (or empty)"
                )


def _correct(frame: pd.DataFrame, raw: pd.Series, source: str) -> pd.Series:
    text = _text(raw).str.lower()
    value = pd.Series(np.select([text.isin(_TRUE), text.isin(_FALSE)], [1.0, 0.0], np.nan),
                      index=frame.index, dtype=np.float64)
    bad = (text != "") & value.isna()
    if bool(bad.any()):
        raise AnalysisInputError(
            f"{source}: column correct holds {_examples(raw[bad])} in row(s) "
            f"{_row_numbers(bad)}; accepted: 1 or 0 (true/false), empty when not scored"
        )
    text_scored = (frame["question_type"] == "text") & value.notna()
    if bool(text_scored.any()):
        raise AnalysisInputError(
            f"{source}: column correct is filled for text question(s) in row(s) "
            f"{_row_numbers(text_scored)}; free notes are never scored, leave correct empty"
        )
    categorical = frame["question_type"].isin(CATEGORICAL_TYPES)
    judged = categorical & value.notna() & (frame["truth"] != "") & (frame["answer"] != "")
    expected = (frame["truth"] == frame["answer"]).astype(np.float64)
    wrong = judged & (value != expected)
    if bool(wrong.any()):
        raise AnalysisInputError(
            f"{source}: column correct contradicts truth and answer in row(s) "
            f"{_row_numbers(wrong)}; for choice, ordinal_grade and direction questions "
            "correct is 1 exactly when answer equals truth"
        )
    no_truth = value.notna() & (frame["truth"] == "")
    if bool(no_truth.any()):
        raise AnalysisInputError(
            f"{source}: column correct is filled but truth is empty in row(s) "
            f"{_row_numbers(no_truth)}; an answer is scored only against a truth"
        )
    return value


def _timestamps(raw: pd.Series, source: str) -> pd.Series:
    text = _text(raw)
    parsed = pd.to_datetime(text.where(text != ""), utc=True, errors="coerce", format="ISO8601")
    bad = parsed.isna()
    if bool(bad.any()):
        raise AnalysisInputError(
            f"{source}: column answer_time holds {_examples(raw[bad])} in row(s) "
            f"{_row_numbers(bad)}; accepted: an ISO 8601 timestamp, e.g. "
            "2026-12-13T14:05:09.120Z"
        )
    return parsed


def _session_index(frame: pd.DataFrame, source: str) -> pd.Series:
    key = ["participant", "session_id"]
    if "session_index" not in frame.columns:
        first = frame.groupby(key, sort=False)["answer_time"].min().reset_index()
        first = first.sort_values(["participant", "answer_time", "session_id"])
        first["session_index"] = first.groupby("participant").cumcount() + 1
        merged = frame[key].merge(first[[*key, "session_index"]], on=key, how="left")
        return pd.Series(merged["session_index"].to_numpy(dtype=np.int64), index=frame.index)
    number = pd.to_numeric(frame["session_index"], errors="coerce")
    bad = number.isna() | (number < 1) | (number != np.round(number))
    if bool(bad.any()):
        raise AnalysisInputError(
            f"{source}: column session_index holds {_examples(frame['session_index'][bad])} in "
            f"row(s) {_row_numbers(bad)}; accepted: whole numbers 1, 2, ... (or leave the "
            "column out to number sessions by their first answer_time)"
        )
    per_session = number.groupby([frame[k] for k in key]).transform("nunique")
    mixed = per_session > 1
    if bool(mixed.any()):
        raise AnalysisInputError(
            f"{source}: column session_index differs within one session in row(s) "
            f"{_row_numbers(mixed)}; a session has one index"
        )
    return number.astype(np.int64)
