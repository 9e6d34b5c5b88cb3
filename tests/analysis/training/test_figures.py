"""Each training figure shows what an independent computation of its data gives."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.special import expit

from analysis.figures import png_bytes
from analysis.training.answers import Answers
from analysis.training.confusion import confusions
from analysis.training.figures import confusion_figure, learning_figure
from analysis.training.learning import learning

PNG = b"\x89PNG\r\n\x1a\n"


def test_confusion_figure_plots_the_crosstab(answers: Answers) -> None:
    frame = answers.frame
    for matrix in confusions(answers):
        figure = confusion_figure(matrix)
        ax = figure.axes[0]
        rows = frame[frame["question"] == matrix.question]
        expected = pd.crosstab(rows["truth"], rows["answer"]).reindex(
            index=list(matrix.levels), columns=list(matrix.levels), fill_value=0)
        assert (np.asarray(ax.images[0].get_array()) == expected.to_numpy()).all()
        assert [t.get_text() for t in ax.get_yticklabels()] == list(expected.index)
        assert [t.get_text() for t in ax.get_xticklabels()] == list(expected.columns)
        shown = [int(t.get_text()) for t in ax.texts]
        assert shown == expected.to_numpy().reshape(-1).tolist()
        assert png_bytes(figure).startswith(PNG)


def test_learning_figure_plots_each_trainee_and_the_class(answers: Answers) -> None:
    result = learning(answers)
    figure = learning_figure(result)
    lines = {line.get_label(): line for line in figure.axes[0].get_lines()}
    scored = answers.frame[answers.frame["correct"].notna()
                           & answers.frame["mode"].isin(["practice", "exam"])]
    per_trainee = scored.groupby(["participant", "session_index"])["correct"].mean()
    for trainee, series in per_trainee.groupby(level=0):
        line = lines[str(trainee)]
        assert list(line.get_xdata()) == list(series.index.get_level_values(1))
        assert np.allclose(line.get_ydata(), series.to_numpy())
    pooled = scored.groupby("session_index")["correct"].mean()
    assert np.allclose(lines["class"].get_xdata(), pooled.index.to_numpy())
    assert np.allclose(lines["class"].get_ydata(), pooled.to_numpy())
    model = result.model
    dashed = lines["mixed model, average trainee"]
    x = np.asarray(dashed.get_xdata())
    assert np.allclose(dashed.get_ydata(),
                       expit(model.intercept + model.slope_per_session * (x - 1)))
    assert png_bytes(figure).startswith(PNG)
