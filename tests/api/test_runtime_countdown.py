"""The countdown ends a trial once the loop has run it for its whole length, not a fixed time
after the start request: a host stall before the trial's first tick must not cut its end."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.api.app import create_app
from backend.api.runtime import CATCH_UP_S
from backend.control.controller import Controller
from backend.hardware.device import Sample
from backend.hardware.profile import load_profile
from backend.hardware.sim_device import SimulatedDevice
from tests.utils.factories import BASE_URL, create_session, make_settings, wait_for_phase

TRIAL_S = 0.3
STALL_S = 0.25  # most of the trial: without the catch-up its recording would be ~0.05 s

# The subject is the countdown on the real clock against a loop thread held up on it.
pytestmark = pytest.mark.realtime


class StallingDevice(SimulatedDevice):
    """The simulated device, whose next read can be made to stall the loop thread once."""

    stall_s = 0.0
    stalled = False  # True while a stall holds the loop thread

    def read_sample(self) -> Sample | None:
        stall, self.stall_s = self.stall_s, 0.0
        if stall:
            self.stalled = True
            time.sleep(stall)  # the subject: the loop thread is held, as a stalled host holds it
            self.stalled = False
        return super().read_sample()


class StallOnStart(Controller):
    """The real controller; each trial's first tick comes ``stall_s`` [s] late."""

    stall_s = STALL_S

    def start_trial(self, *args: object, **kwargs: object) -> None:
        assert isinstance(self.device, StallingDevice)
        self.device.stall_s = self.stall_s
        super().start_trial(*args, **kwargs)  # type: ignore[arg-type]


@pytest.fixture
def stalled(tmp_path: Path) -> Iterator[TestClient]:
    settings = make_settings(tmp_path, trial_seconds=TRIAL_S)
    profile = load_profile(settings.device_profile) if settings.device_profile else None
    controller = StallOnStart(StallingDevice(profile), settings.control)
    controller.start()  # an app given a controller leaves starting and stopping it to its owner
    try:
        with TestClient(create_app(settings, controller), headers={"Origin": BASE_URL}) as client:
            yield client
    finally:
        controller.stop()


def test_a_trial_whose_first_tick_is_late_still_runs_its_whole_length(
    stalled: TestClient,
) -> None:
    sid = create_session(stalled)["id"]
    trial_id = stalled.post(f"/api/sessions/{sid}/trials/start").json()["current_trial"]["id"]
    wait_for_phase(stalled, sid, "awaiting_rating")
    service = stalled.app.state.runtime.service  # type: ignore[attr-defined]
    t = np.asarray(service.load_telemetry(trial_id)["t"], dtype=np.float64)
    # rows every 1 ms from the first tick; a full trial spans its length less one period
    assert t[-1] - t[0] >= TRIAL_S - 0.002, t[-1] - t[0]


def test_a_loop_that_does_not_run_the_trial_does_not_hold_the_countdown_past_its_cap(
    tmp_path: Path,
) -> None:
    settings = make_settings(tmp_path, trial_seconds=TRIAL_S)
    profile = load_profile(settings.device_profile) if settings.device_profile else None
    device = StallingDevice(profile)
    controller = StallOnStart(device, settings.control)
    controller.stall_s = TRIAL_S + CATCH_UP_S + 1.5  # the loop thread hangs long past the cap
    controller.start()
    try:
        with TestClient(create_app(settings, controller), headers={"Origin": BASE_URL}) as client:
            sid = create_session(client)["id"]
            client.post(f"/api/sessions/{sid}/trials/start")
            wait_for_phase(client, sid, "awaiting_rating")
            assert device.stalled  # ended by the cap, while the loop still hangs
    finally:
        controller.stop()
