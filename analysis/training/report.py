"""Write the training report folder: ``report.html`` (self-contained), ``summary.json`` (with
the ``training`` key), ``tables/*.csv`` and ``figures/*.png`` (confusion matrices, learning
curves)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from analysis.figures import data_uri, png_bytes
from analysis.training import figures
from analysis.training.answers import Answers, load_many
from analysis.training.pipeline import TrainingAnalysis, analyze_answers, summary, tables

TEMPLATE_FILE = "report_template.html"  # jinja2, autoescaped; beside this module
MAX_LISTED = 40  # longer lists are cut in the HTML, full in the CSV tables


def file_name(question: str) -> str:
    """A question id made safe for a file name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", question)


def _num(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{float(value):.{digits}f}"


def write_training_report(analysis: TrainingAnalysis, out_dir: Path,
                          title: str | None = None) -> dict[str, Any]:
    """Write the report folder and return the summary that went into ``summary.json``."""
    from jinja2 import Environment

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "tables").mkdir(exist_ok=True)
    (out_dir / "figures").mkdir(exist_ok=True)
    data = summary(analysis)
    (out_dir / "summary.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n",
                                          encoding="utf-8")
    for name, table in tables(analysis).items():
        table.to_csv(out_dir / "tables" / f"{file_name(name)}.csv", index=False)
    pngs: dict[str, bytes] = {}
    for matrix in analysis.confusion:
        pngs[f"confusion_{file_name(matrix.question)}"] = png_bytes(
            figures.confusion_figure(matrix))
    if analysis.learning.curve:
        pngs["learning_curves"] = png_bytes(figures.learning_figure(analysis.learning))
    for name, png in pngs.items():
        (out_dir / "figures" / f"{name}.png").write_bytes(png)
    template = (resources.files("analysis.training") / TEMPLATE_FILE).read_text(encoding="utf-8")
    html = Environment(autoescape=True).from_string(template).render(
        title=title or f"Crepitus training analysis: {Path(analysis.answers.source).name}",
        s=data,
        t=data["training"],
        images={name: data_uri(png) for name, png in pngs.items()},
        file_name=file_name,
        max_listed=MAX_LISTED,
        num=_num,
    )
    (out_dir / "report.html").write_text(html, encoding="utf-8")
    return data


def run(paths: Sequence[Path], out_dir: Path) -> dict[str, Any]:
    """``crepitus analyze`` on answers CSVs: all inputs as one class, one report in ``out_dir``.

    Raises:
        AnalysisInputError: an input breaks the answers contract.
    """
    answers = load_many(paths)
    return write_training_report(analyze_answers(answers), out_dir)


def run_answers(answers: Answers, out_dir: Path) -> dict[str, Any]:
    """The training report of answers already loaded (e.g. from a data folder)."""
    return write_training_report(analyze_answers(answers), out_dir)
