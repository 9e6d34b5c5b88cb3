"""A two-interval trial (issue 14, item 3): the first stimulus, a pause, the second stimulus.

A threshold trial presents the reference and the comparison in an order the chooser drew. The
controller runs it as one trial with one recording, whose :class:`TwoIntervalRender` update is a
sequence of three segments timed on the loop's clock from the trial's first tick:

======== ===================================== =========================================
segment  time from the first tick [s]          command
======== ===================================== =========================================
first    0 … interval                          the first model, on the host
pause    interval … interval + pause           zero current (the passive dummy, no model)
second   interval + pause … 2·interval + pause the second model, started again at rest
after    later, until the trial is ended        zero current
======== ===================================== =========================================

Each interval's model starts at rest at the motion of its own first tick (a fresh
:class:`~backend.control.update.HostRender`), so the stick-slip state restarts at each interval
and nothing stored in the first carries into the second. Faults and e-stops cut the trial as
any other (the loop stops calling the update and zeroes the command).

Two-interval trials are always rendered on the host, also on a device that renders on its own:
switching the device's renderer mid-trial would need a parameter upload and a render restart
inside the trial, with a gap the trial's timing does not allow for. Both models are validated
against the device profile at the loop period before the trial starts.

The segment boundaries are the plan's (stored with the trial, ``trial_intervals``), in loop-clock
time from the trial's first tick; the trace's time column ``t`` runs from its first row on the
same time base, so :meth:`TwoIntervalPlan.segment_at` of ``t − t[0]`` says which interval a row
belongs to.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from backend.control.update import ZERO_OUTPUT, HostRender, Measured, Output
from backend.model.actuator import ActuatorChain
from backend.model.render import RenderModel

Segment = Literal["first", "pause", "second", "after"]


@dataclass(frozen=True, slots=True)
class TwoIntervalPlan:
    """What a two-interval trial renders (immutable; it crosses to the controller's process).

    Attributes:
        first / second: the render models of the two intervals, in presentation order.
        interval_seconds: the length of each interval [s], > 0.
        pause_seconds: the pause between them [s], ≥ 0.
    """

    first: RenderModel
    second: RenderModel
    interval_seconds: float
    pause_seconds: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.interval_seconds) and self.interval_seconds > 0):
            raise ValueError(
                f"interval_seconds must be a finite number > 0 s, got {self.interval_seconds}"
            )
        if not (math.isfinite(self.pause_seconds) and self.pause_seconds >= 0):
            raise ValueError(
                f"pause_seconds must be a finite number ≥ 0 s, got {self.pause_seconds}"
            )

    @property
    def total_seconds(self) -> float:
        """interval + pause + interval [s]."""
        return 2 * self.interval_seconds + self.pause_seconds

    def segment_at(self, elapsed: float) -> Segment:
        """The segment live ``elapsed`` seconds after the trial's first tick."""
        if elapsed < self.interval_seconds:
            return "first"
        if elapsed < self.interval_seconds + self.pause_seconds:
            return "pause"
        if elapsed < self.total_seconds:
            return "second"
        return "after"


class TwoIntervalRender:
    """The update of a two-interval trial (see the module docstring).

    Args:
        plan: the two models and the segment lengths.
        host: builds the host update of one model (a fresh one starts at rest).
    """

    renderer = "host"

    def __init__(self, plan: TwoIntervalPlan, host: Callable[[RenderModel], HostRender]) -> None:
        self.plan = plan
        self._host = host
        self._start: float | None = None
        self._first = host(plan.first)
        self._second: HostRender | None = None
        #: The segment of the last tick (None before the first).
        self.segment: Segment | None = None

    def update(self, measured: Measured, period: float) -> Output:
        start = self._start
        if start is None:
            start = self._start = measured.now
        segment = self.plan.segment_at(measured.now - start)
        self.segment = segment
        if segment == "first":
            return self._first.update(measured, period)
        if segment == "second":
            second = self._second
            if second is None:  # its model starts at rest, at this tick's motion
                second = self._second = self._host(self.plan.second)
            return second.update(measured, period)
        return ZERO_OUTPUT


def two_interval_update(
    plan: TwoIntervalPlan,
    validate: Callable[[RenderModel, str], None],
    actuator: ActuatorChain,
    motor_sign: int,
) -> TwoIntervalRender:
    """The update of ``plan`` on the host, after ``validate(model, which)`` passed for both
    models (it raises, naming the interval, for one the device cannot present)."""
    validate(plan.first, "first interval's ")
    validate(plan.second, "second interval's ")

    def host(model: RenderModel) -> HostRender:
        return HostRender(model, actuator, motor_sign)

    return TwoIntervalRender(plan, host)
