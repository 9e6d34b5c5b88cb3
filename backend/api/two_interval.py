"""Two-interval (threshold) trials in the running lab: the controller's plan of a trial and the
participant screen's timing (issue 14, item 3).

A threshold trial's stimuli come from the store (:meth:`SessionService.trial_intervals`); the
controller gets both as a :class:`~backend.control.two_interval.TwoIntervalPlan`. Each
interval lasts the design's ``trial_seconds`` and the pause its ``pause_seconds``, as stored
with the trial (``trial_intervals``), so the plan, the countdown, the participant's screen and
the stored segment boundaries agree; the server's ``--trial-seconds`` (a grid trial's length)
does not change them. The participant's screen gets only the timing and the question
(:func:`participant_timing`).
"""

from __future__ import annotations

import asyncio

from backend.api.models import TwoIntervalOut
from backend.control.two_interval import TwoIntervalPlan
from backend.model import render
from backend.model.params import StickSlipParams
from backend.store.service import SessionService
from backend.study.adaptive.lab_threshold import FIRST, SECOND


async def plan_for(
    service: SessionService, session_id: str, trial_id: str
) -> TwoIntervalPlan | None:
    """The controller's plan of a two-interval trial; None for a one-stimulus trial."""
    intervals = await asyncio.to_thread(service.trial_intervals, session_id, trial_id)
    if intervals is None:
        return None
    return TwoIntervalPlan(
        first=render.from_stick_slip(StickSlipParams.from_symbols(intervals.first)),
        second=render.from_stick_slip(StickSlipParams.from_symbols(intervals.second)),
        interval_seconds=intervals.interval_seconds,
        pause_seconds=intervals.pause_seconds,
    )


def participant_timing(service: SessionService, session_id: str) -> TwoIntervalOut | None:
    """The participant screen's two-interval timing and question; None for other sessions."""
    design = service.threshold_design(session_id)
    if design is None:
        return None
    return TwoIntervalOut(
        interval_seconds=design.interval_seconds,
        pause_seconds=design.pause_seconds,
        question=design.question,
        first_value=FIRST,
        second_value=SECOND,
    )
