"""A whole trial in virtual time: a 60 s trial is stepped without waiting, and the same run
gives the same trace, to the bit. How long it takes in wall time is measured by
``benchmarks/loop.py --virtual-trial 60``, not asserted here."""

import numpy as np

from backend.clock import VirtualClock
from backend.control import Controller, ControlSettings, TrialRecording
from backend.model.params import PAPER_BEST
from tests.control.devices import TamperedDevice


def run_trial(seconds: float) -> tuple[TrialRecording, list[tuple[float, float, int]]]:
    clock = VirtualClock()
    device = TamperedDevice(clock)
    controller = Controller(device, ControlSettings(), clock=clock)
    controller.start(thread=False)
    live = controller.subscribe(max_batches=100_000)
    try:
        controller.run_for(0.1)
        controller.start_trial(PAPER_BEST, "sixty")
        controller.run_for(seconds)
        recording = controller.end_trial()
    finally:
        controller.stop()
    return recording, [(s.t, s.torque, s.phase) for s in live.poll(0.0)]


def test_a_60_s_trial_runs_in_virtual_time() -> None:
    recording, live = run_trial(60.0)
    assert len(recording) == 60_000 and not recording.truncated
    assert recording.quality["ticks"] == 60_000.0
    assert recording.quality["new_sample_fraction"] == 1.0
    assert recording.quality["degraded"] == 0.0
    phase = recording.columns["phase"]
    assert np.count_nonzero(np.diff(phase.astype(int)) != 0) > 50  # many stick-slip cycles
    assert len(live) == 200 * 60 + 20  # 200 Hz over the 60.1 s the loop ran


def test_the_same_trial_gives_the_same_trace_and_live_stream_to_the_bit() -> None:
    first, first_live = run_trial(5.0)
    second, second_live = run_trial(5.0)
    assert len(first) == 5_000
    for name, column in first.columns.items():
        assert column.tobytes() == second.columns[name].tobytes(), name
    assert dict(first.quality) == dict(second.quality)
    assert first_live == second_live
