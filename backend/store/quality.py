"""Checking a trial's link-quality record (``TrialRecording.quality``) before it is stored.

Keys (:data:`~backend.model.trace.QUALITY_KEYS`): ``ticks`` (loop ticks),
``new_sample_fraction`` (0–1), ``longest_gap_ms`` (ms), ``bad_frames``, ``crc_errors``,
``saturated_ticks`` (counts) and ``degraded`` (0/1 or bool, the controller's flag).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from backend.store.records import QUALITY_FIELDS
from backend.study.errors import StudyError
from backend.study.snapshots import TrialQuality

_COUNTS = ("ticks", "bad_frames", "crc_errors", "saturated_ticks")


def parse_quality(trial_id: str, quality: Mapping[str, float]) -> TrialQuality:
    """Raises: StudyError naming the missing, unknown or out-of-range keys."""
    where = f"quality of trial {trial_id}"
    missing = [name for name in QUALITY_FIELDS if name not in quality]
    unknown = sorted(set(quality) - set(QUALITY_FIELDS))
    if missing or unknown:
        raise StudyError(
            f"{where}: missing {missing or 'none'}, unknown {unknown or 'none'}; accepted keys: "
            f"{', '.join(QUALITY_FIELDS)}"
        )
    try:
        values = {name: float(quality[name]) for name in QUALITY_FIELDS}
    except (TypeError, ValueError):
        raise StudyError(f"{where}: every value must be a number, got {dict(quality)}") from None
    bad = [name for name, value in values.items() if not math.isfinite(value) or value < 0]
    bad += [name for name in _COUNTS if not values[name].is_integer()]
    if not values["new_sample_fraction"] <= 1.0:
        bad.append("new_sample_fraction")
    if values["degraded"] not in (0.0, 1.0):
        bad.append("degraded")
    if bad:
        raise StudyError(
            f"{where}: bad {', '.join(sorted(set(bad)))} in {dict(quality)}; counts are "
            "non-negative integers, new_sample_fraction is in [0, 1], longest_gap_ms ≥ 0 and "
            "degraded is 0 or 1"
        )
    return TrialQuality(
        ticks=int(values["ticks"]),
        new_sample_fraction=values["new_sample_fraction"],
        longest_gap_ms=values["longest_gap_ms"],
        bad_frames=int(values["bad_frames"]),
        crc_errors=int(values["crc_errors"]),
        saturated_ticks=int(values["saturated_ticks"]),
        degraded=bool(values["degraded"]),
    )
