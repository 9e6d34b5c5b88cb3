"""The one error type the analysis raises for bad input.

The message is a single line saying what was wrong, where (file, column, row) and what is
accepted, so the CLI can print it as is (exit code 2).
"""

from __future__ import annotations


class AnalysisInputError(ValueError):
    """The ratings or trace input cannot be analysed as given."""
