"""``crepitus export`` of a threshold session writes the intervals CSV (both stimuli, their
order and the answer) next to the ratings CSV."""

from __future__ import annotations

import csv
from pathlib import Path

from backend.cli import main
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from tests.store.helpers import StepClock
from tests.utils.threshold_lab import THRESHOLD_QUICK, chosen_by, threshold_experiments


def test_export_writes_the_intervals_csv_of_a_threshold_session(tmp_path: Path) -> None:
    data = tmp_path / "data"
    experiments = threshold_experiments(tmp_path / "experiments", budget=2)
    service = SessionService(data / DB_FILENAME, experiments, clock=StepClock())
    sid = service.create_session(THRESHOLD_QUICK, "P05", "experimenter").session_id
    chosen = []
    for n in range(2):
        trial = service.start_trial(sid, "experimenter")
        service.end_trial(sid, "experimenter")
        intervals = service.trial_intervals(sid, trial.trial_id)
        assert intervals is not None
        value = chosen_by(intervals.first, intervals.second)
        chosen.append("first" if value == 1.0 else "second")
        service.submit_rating(sid, trial.trial_id, value, f"export-key-{n}", "participant")
    service.close()
    out = tmp_path / "out"
    assert main(["export", "--data", str(data), "--out", str(out)]) == 0
    written = sorted(p.name for p in out.iterdir())
    assert len(written) == 2 and written[1].endswith("_intervals.csv"), written
    with (out / written[1]).open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["answer"] for r in rows] == chosen
    assert all(r["first_T_smax"] != r["second_T_smax"] for r in rows)
