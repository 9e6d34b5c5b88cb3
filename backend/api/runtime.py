"""The running lab: one controller, one session service, at most one trial at a time.

Starting a trial asks the study engine for the next trial (its parameters) and hands them to
the controller; a countdown ends it once the loop has run it for the trial length, unless the
experimenter ends or interrupts it first. Controller faults and e-stops arrive on the control
thread and are moved to the event loop at once (no SQL on the control thread). SQL runs on
worker threads, never on the event loop. A trial's trace is handed to the same store call that
ends it (written and fsynced before that commit), so a trial never counts as ended while its
trace is only in memory; a trace that cannot be saved leaves the trial ``trace_missing``, with
the reason audited.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any

from backend.api import two_interval
from backend.control import ControllerError, ControllerLike
from backend.settings import Settings
from backend.store.service import SessionService
from backend.study.errors import InvalidTransition, StudyError
from backend.study.snapshots import SessionView

log = logging.getLogger(__name__)


#: The longest a countdown waits [s], past the trial's length, for the loop to have run it in
#: full (:meth:`LabRuntime._until_run_in_full`).
CATCH_UP_S = 1.0


class DeviceRefused(Exception):
    """The device cannot run a trial now (e-stop latched, fault, not running): 409."""


@dataclass(eq=False)
class ActiveTrial:
    session_id: str
    trial_id: str
    started: float  # time.monotonic() s
    deadline: float  # time.monotonic() s
    countdown: asyncio.Task[None] | None = field(default=None, repr=False)

    def seconds_left(self) -> float:
        return max(0.0, self.deadline - time.monotonic())


class LabRuntime:
    """Glue between the API, the controller and the session service. Event-loop only."""

    def __init__(
        self, settings: Settings, controller: ControllerLike, service: SessionService
    ) -> None:
        self.settings = settings
        self.controller = controller
        self.service = service
        self._active: ActiveTrial | None = None
        self._lock = asyncio.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._background: set[asyncio.Task[Any]] = set()
        #: Counts a session's paired tablets (set by the app from its token registry).
        self.count_tablets: Callable[[str], int] | None = None

    # -- life cycle -------------------------------------------------------------------------

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self.controller.add_fault_listener(self._on_fault_from_control_thread)

    async def stop(self) -> None:
        async with self._lock:
            active = self._active
            if active is not None:
                await self._abandon(active, "the server stopped during the trial", "system")
        if self._background:
            await asyncio.wait(self._background, timeout=10.0)

    # -- queries ----------------------------------------------------------------------------

    @property
    def active(self) -> ActiveTrial | None:
        return self._active

    def seconds_left(self, session_id: str) -> float | None:
        active = self._active
        if active is None or active.session_id != session_id:
            return None
        return active.seconds_left()

    def tablets_paired(self, session_id: str) -> int:
        return self.count_tablets(session_id) if self.count_tablets else 0

    def trial_seconds(self, view: SessionView) -> float:
        return self.settings.trial_seconds or view.trial_seconds

    # -- trial control ----------------------------------------------------------------------

    async def start_trial(self, session_id: str) -> SessionView:
        async with self._lock:
            if self._active is not None:
                raise InvalidTransition(
                    f"trial {self._active.trial_id} of session {self._active.session_id} is "
                    "running; end or interrupt it before starting another"
                )
            status = self.controller.status()
            if status.estopped:
                raise DeviceRefused("the e-stop is latched; clear it (with confirmation) first")
            if status.faults:
                raise DeviceRefused(
                    f"the device reports faults ({', '.join(status.faults)}); clear them first"
                )
            trial = await asyncio.to_thread(self.service.start_trial, session_id, "experimenter")
            plan = await two_interval.plan_for(self.service, session_id, trial.trial_id)
            try:
                model = trial.render_model if trial.render_model is not None else trial.params
                assert model is not None  # a trial stores its model or the paper's params
                self.controller.start_trial(plan or model, trial.trial_id)
            except ControllerError as error:
                await asyncio.to_thread(
                    self.service.interrupt_trial,
                    session_id,
                    f"the controller refused the trial: {error}",
                    "system",
                )
                raise DeviceRefused(f"the controller refused the trial: {error}") from error
            view = await asyncio.to_thread(self.service.get_session, session_id)
            now = time.monotonic()
            length = plan.total_seconds if plan is not None else self.trial_seconds(view)
            active = ActiveTrial(session_id, trial.trial_id, now, now + length)
            active.countdown = asyncio.create_task(self._countdown(active))
            self._active = active
            return view

    async def end_trial(self, session_id: str, actor: str) -> SessionView:
        async with self._lock:
            active = self._active
            if active is None or active.session_id != session_id:
                # No trial of ours runs: let the study engine say what state the session is in.
                return await asyncio.to_thread(self.service.end_trial, session_id, actor)
            return await self._finish(active, actor)

    async def interrupt_trial(self, session_id: str, reason: str, actor: str) -> SessionView:
        async with self._lock:
            active = self._active
            if active is None or active.session_id != session_id:
                return await asyncio.to_thread(
                    self.service.interrupt_trial, session_id, reason, actor
                )
            return await self._abandon(active, reason, actor)

    async def void_trial(
        self, session_id: str, trial_id: str, reason: str, actor: str
    ) -> SessionView:
        """Void a trial; if it is the running one, stop the controller's trial first."""
        async with self._lock:
            active = self._active
            recording = None
            if active is not None and active.trial_id == trial_id:
                self._detach(active)
                recording = await self._stop_controller_trial()
            trace, quality = _trace_of(recording)
            return await asyncio.to_thread(
                self.service.void_trial, session_id, trial_id, reason, actor, trace, quality
            )

    async def interrupt_active(self, reason: str) -> None:
        """Interrupt whatever trial runs (e-stop, fault); nothing if none."""
        async with self._lock:
            active = self._active
            if active is not None:
                try:
                    await self._abandon(active, reason, "system")
                except StudyError as error:
                    log.warning("could not mark trial %s interrupted: %s", active.trial_id, error)

    # -- internals (called with the lock held) -----------------------------------------------

    def _detach(self, active: ActiveTrial) -> None:
        self._active = None
        task = active.countdown
        if task is not None and task is not asyncio.current_task():
            task.cancel()

    async def _stop_controller_trial(self) -> Any:
        """End the controller's trial (torque to zero at once) and collect its recording.

        On a worker thread: ``end_trial`` zeroes the torque immediately but then waits (up to
        0.5 s) for the loop to close the recording, which must not block the event loop.
        """
        try:
            return await asyncio.to_thread(self.controller.end_trial)
        except ControllerError as error:
            log.info("controller had no trial to end: %s", error)
            return None

    async def _finish(self, active: ActiveTrial, actor: str) -> SessionView:
        self._detach(active)
        recording = await self._stop_controller_trial()  # torque to zero before any bookkeeping
        trace, quality = _trace_of(recording)
        # one step: the trace is durable before the trial counts as ended
        return await asyncio.to_thread(
            self.service.end_trial, active.session_id, actor, trace, quality
        )

    async def _abandon(self, active: ActiveTrial, reason: str, actor: str) -> SessionView:
        self._detach(active)
        recording = await self._stop_controller_trial()
        trace, quality = _trace_of(recording)
        return await asyncio.to_thread(
            self.service.interrupt_trial, active.session_id, reason, actor, trace, quality
        )

    def _spawn(self, coroutine: Coroutine[Any, Any, Any]) -> None:
        task = asyncio.create_task(coroutine)
        self._background.add(task)
        task.add_done_callback(self._background_done)

    def _background_done(self, task: asyncio.Task[Any]) -> None:
        self._background.discard(task)
        if not task.cancelled() and task.exception() is not None:
            log.error("background work failed: %r", task.exception())

    async def _countdown(self, active: ActiveTrial) -> None:
        await asyncio.sleep(active.seconds_left())
        await self._until_run_in_full(active)
        async with self._lock:
            if self._active is active:
                try:
                    await self._finish(active, "system")
                except StudyError as error:
                    log.warning("could not end trial %s on time: %s", active.trial_id, error)

    async def _until_run_in_full(self, active: ActiveTrial) -> None:
        """Wait until the loop has run the trial for its whole length.

        The trial's own rows time it, not the wall clock since the start request: a host stall
        between the request and the trial's first tick would otherwise cut its end (for a
        two-interval trial, the second stimulus). At most :data:`CATCH_UP_S` past the deadline.
        """
        length = active.deadline - active.started
        give_up = active.deadline + CATCH_UP_S
        while True:
            status = await asyncio.to_thread(self.controller.status)
            if status.trial_key != active.trial_id:
                return  # cut, or ended by the experimenter
            left = min(length - status.trial_recorded_s, give_up - time.monotonic())
            if left <= 0.0:
                return
            await asyncio.sleep(left)

    # -- faults from the control thread ------------------------------------------------------

    def _on_fault_from_control_thread(self, reason: str) -> None:
        loop = self._loop
        if loop is None:
            return
        with contextlib.suppress(RuntimeError):  # loop already closed at shutdown
            loop.call_soon_threadsafe(self._on_fault, reason)

    def _on_fault(self, reason: str) -> None:
        self._spawn(self.interrupt_active(f"cut by the controller: {reason}"))


def _trace_of(recording: Any) -> tuple[Any, Any]:
    """The recording's columns and link quality (None before the controller records it)."""
    if recording is None:
        return None, None
    return recording.columns, getattr(recording, "quality", None)
