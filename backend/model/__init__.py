"""The pure physics of the patient dummy: no I/O, no clock; time and period are passed in."""

from backend.model.params import PAPER_BEST, PAPER_REFERENCE, SYMBOLS, UNITS, StickSlipParams

__all__ = ["PAPER_BEST", "PAPER_REFERENCE", "SYMBOLS", "UNITS", "StickSlipParams"]
