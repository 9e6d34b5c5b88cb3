"""The controller in a child process: same behaviour through the pipes."""

import time

import numpy as np
import pytest

from backend.control import QUALITY_KEYS, ControllerError, ControlSettings
from backend.control.process import ProcessController
from backend.model.params import PAPER_BEST
from backend.study.presets import load_preset
from tests.control.devices import TOLERANT_STALE_MS, relaxed_profile
from tests.utils.waiting import wait_for


@pytest.mark.realtime
def test_process_controller_runs_trials_streams_and_estops() -> None:
    controller = ProcessController(
        "sim", ControlSettings(stale_sample_ms=TOLERANT_STALE_MS), profile=relaxed_profile()
    )
    controller.start()
    try:
        reasons: list[str] = []
        controller.add_fault_listener(reasons.append)
        subscription = controller.subscribe()
        status = controller.status()
        assert status.running and status.device_kind == "sim" and not status.torque_enabled
        controller.start_trial(PAPER_BEST, "p1")
        time.sleep(0.3)
        recording = controller.end_trial()
        assert recording.trial_key == "p1" and len(recording) > 100
        assert np.any(recording.columns["command"] != 0.0)
        assert recording.renderer == "host" and set(recording.quality) == set(QUALITY_KEYS)
        assert controller.status().last_trial_quality == recording.quality
        assert wait_for(lambda: len(subscription.poll(0.05)) > 0)
        controller.start_trial(load_preset("rigidity-lead-pipe"), "r1")  # a render model
        time.sleep(0.2)
        rigid = controller.end_trial()
        assert len(rigid) > 50 and np.array_equal(rigid.columns["torque_rigidity"],
                                                  rigid.columns["torque"])
        controller.start_trial(PAPER_BEST, "p2")
        controller.estop()
        assert wait_for(lambda: reasons == ["e-stop"])
        assert controller.status().estopped
        with pytest.raises(ControllerError, match="e-stop is latched"):
            controller.start_trial(PAPER_BEST, "p3")
        controller.end_trial()
        controller.clear_estop()
        assert wait_for(lambda: not controller.status().estopped)
        assert controller.timing_snapshot().ticks > 100
    finally:
        controller.stop()
    with pytest.raises(ControllerError, match="not running"):
        controller.status()


@pytest.mark.realtime
def test_process_controller_reports_a_bad_device_at_start() -> None:
    controller = ProcessController("serial:/dev/does-not-exist")
    with pytest.raises(ControllerError, match="cannot open /dev/does-not-exist"):
        controller.start()
