"""Link quality per trial: checked, stored with the trace, shown in snapshots and the export."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from backend.store.quality import parse_quality
from backend.store.service import SessionService
from backend.study.errors import StudyError
from tests.store.helpers import make_columns, run_to_rating

GOOD = {
    "ticks": 60_000, "new_sample_fraction": 0.96, "longest_gap_ms": 3.0, "bad_frames": 0,
    "crc_errors": 0, "saturated_ticks": 12, "degraded": 0,
}  # fmt: skip


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"crc_errors": None}, "missing \\['crc_errors'\\]"),
        ({"speed": 1.0}, "unknown \\['speed'\\]"),
        ({"new_sample_fraction": 1.2}, "bad new_sample_fraction"),
        ({"ticks": 10.5}, "bad ticks"),
        ({"longest_gap_ms": float("nan")}, "bad longest_gap_ms"),
        ({"degraded": 2}, "bad degraded"),
        ({"bad_frames": "many"}, "must be a number"),
    ],
)
def test_bad_quality_is_refused_with_the_key_named(change: dict[str, object], words: str) -> None:
    quality = {**GOOD, **change}
    quality = {k: v for k, v in quality.items() if v is not None}
    with pytest.raises(StudyError, match=words):
        parse_quality("t1", quality)  # type: ignore[arg-type]


def test_quality_is_exported_per_trial_and_empty_without_a_record(
    service: SessionService, tmp_path: Path
) -> None:
    sid = service.create_session("crepitus_rating", "P01", "experimenter", seed=2).session_id
    service.start_trial(sid, "experimenter")
    view = service.end_trial(sid, "system", trace=make_columns(10), quality=GOOD)
    assert view.trials[0].quality is not None and view.trials[0].quality.saturated_ticks == 12
    service.submit_rating(sid, view.trials[0].trial_id, 2.0, "k1", "participant")
    run_to_rating(service, sid)  # ended without trace or quality
    with open(service.export_session_csv(sid, tmp_path), newline="") as handle:
        first, second = list(csv.DictReader(handle))[:2]
    assert (first["link_quality"], first["degraded"], first["ticks"]) == ("0.96", "false", "60000")
    assert (first["saturated_ticks"], first["trace_missing"]) == ("12", "false")
    assert (second["link_quality"], second["degraded"], second["trace_missing"]) == ("", "", "true")


def test_a_bad_quality_record_does_not_cost_the_trace(service: SessionService) -> None:
    sid = service.create_session("crepitus_rating", "P01", "experimenter", seed=2).session_id
    trial_id = service.start_trial(sid, "experimenter").trial_id
    service.end_trial(sid, "system", trace=make_columns(10), quality={"ticks": 5})
    trial = service.get_session(sid).trials[0]
    assert trial.has_telemetry and trial.quality is None
    assert len(service.load_telemetry(trial_id)["t"]) == 10
    entry = service.audit_log(sid)[-1]
    assert "link quality was not recorded" in str(entry.after["trace_problem"])
