"""The console's session view carries each trial's link quality and trace_missing flag."""

from __future__ import annotations

from pathlib import Path

from backend.api.views import session_out
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from tests.store.helpers import EXPERIMENTS, make_columns

QUALITY = {
    "ticks": 1000, "new_sample_fraction": 0.69, "longest_gap_ms": 18.5, "bad_frames": 12,
    "crc_errors": 9, "saturated_ticks": 3, "degraded": 1,
}  # fmt: skip


def test_session_out_shows_quality_and_trace_missing(tmp_path: Path) -> None:
    service = SessionService(tmp_path / DB_FILENAME, EXPERIMENTS)
    try:
        sid = service.create_session("crepitus_rating", "P01", "experimenter", seed=1).session_id
        service.start_trial(sid, "experimenter")
        service.end_trial(sid, "system", trace=make_columns(10), quality=QUALITY)
        service.submit_rating(sid, service.get_session(sid).trials[0].trial_id, 2.0, "k1",
                              "participant")
        service.start_trial(sid, "experimenter")
        view = service.end_trial(sid, "system")  # no trace handed over
    finally:
        service.close()
    out = session_out(view, None, 60.0, reveal_params=True)
    first, second = out.trials[0], out.trials[1]
    assert first.quality is not None
    assert (first.quality.new_sample_fraction, first.quality.degraded) == (0.69, True)
    assert first.quality.crc_errors == 9 and not first.trace_missing
    assert second.quality is None and second.trace_missing
