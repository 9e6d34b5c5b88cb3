"""Two-interval (threshold) trials in the running lab: the controller's plan of a trial and the
participant screen's timing (issue 14, item 3).

A threshold trial's stimuli come from the store (:meth:`SessionService.trial_intervals`); the
controller gets both as a :class:`~backend.control.two_interval.TwoIntervalPlan`. Each
interval lasts the design's ``trial_seconds``, or the server's ``--trial-seconds`` when given
(a short-trial test server), so the plan, the countdown and the participant's screen agree.
The participant's screen gets only the timing and the question (:func:`participant_timing`).
"""

from __future__ import annotations

import asyncio

from backend.api.models import TwoIntervalOut
from backend.control.two_interval import TwoIntervalPlan
from backend.model import render
from backend.model.params import StickSlipParams
from backend.settings import Settings
from backend.store.service import SessionService
from backend.study.adaptive.lab_threshold import FIRST, SECOND, ThresholdDesign


def interval_seconds(settings: Settings, design: ThresholdDesign) -> float:
    """Each interval's length [s]: the server's trial length if set, else the design's."""
    return settings.trial_seconds or design.interval_seconds


async def plan_for(
    service: SessionService, settings: Settings, session_id: str, trial_id: str
) -> TwoIntervalPlan | None:
    """The controller's plan of a two-interval trial; None for a one-stimulus trial."""
    intervals = await asyncio.to_thread(service.trial_intervals, session_id, trial_id)
    if intervals is None:
        return None
    design = await asyncio.to_thread(service.threshold_design, session_id)
    assert design is not None  # a trial with two stimuli belongs to a threshold session
    return TwoIntervalPlan(
        first=render.from_stick_slip(StickSlipParams.from_symbols(intervals.first)),
        second=render.from_stick_slip(StickSlipParams.from_symbols(intervals.second)),
        interval_seconds=interval_seconds(settings, design),
        pause_seconds=intervals.pause_seconds,
    )


def participant_timing(
    service: SessionService, settings: Settings, session_id: str
) -> TwoIntervalOut | None:
    """The participant screen's two-interval timing and question; None for other sessions."""
    design = service.threshold_design(session_id)
    if design is None:
        return None
    return TwoIntervalOut(
        interval_seconds=interval_seconds(settings, design),
        pause_seconds=design.pause_seconds,
        question=design.question,
        first_value=FIRST,
        second_value=SECOND,
    )
