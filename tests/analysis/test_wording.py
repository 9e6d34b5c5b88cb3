from __future__ import annotations

from analysis.factorial_anova import AnovaRow
from analysis.wording import format_f, format_p, paper_sentence


def test_p_and_f_in_the_papers_style() -> None:
    assert format_p(1.53e-11) == "1.53E-11"
    assert format_p(3.89e-5) == "3.89E-5"
    assert format_p(0.11) == ".11"
    assert format_p(0.0042) == ".004"
    assert format_p(float("nan")) == "n/a"
    assert (format_f(31.6), format_f(11.2), format_f(2.29)) == ("31.6", "11.2", "2.29")


def test_sentences() -> None:
    significant = AnovaRow("T_smax", 1.0, 2, 0.5, 31.6, 1.53e-11, 0.4)
    assert paper_sentence(significant, 108) == (
        "T_smax had a significant impact on the ratings (F(2, 108) = 31.6, p = 1.53E-11)."
    )
    null = AnovaRow("T_k", 1.0, 2, 0.5, 2.29, 0.11, 0.04)
    assert paper_sentence(null, 108) == (
        "T_k did not have a statistically significant effect on the rating "
        "(F(2, 108) = 2.29, p = .11)."
    )
    interaction = AnovaRow("T_k:J", 1.0, 4, 0.25, 0.5, 0.7, 0.01)
    assert paper_sentence(interaction, 108).startswith("The T_k:J interaction did not")
