"""The real-time controller: a fixed-rate read → update → write loop, in a thread or stepped.

Each period (1 ms by default) the :class:`~backend.control.loop.ControlLoop` reads the latest
device sample, runs the safety supervisor, estimates φ̇ and φ̈ from the encoder, runs the trial's
update (the trial's render model stepped with the *measured* period, then −T + gear-friction
compensation → saturation → current; or the device's own renderer) and writes the command —
the device's heartbeat. It sleeps to the next absolute deadline of its clock.

Serving runs the loop in its own thread on the real clock (:meth:`Controller.start`). Tests
give a :class:`~backend.clock.VirtualClock` and step it: ``start(thread=False)`` then
:meth:`Controller.run_for` runs the ticks synchronously, so a 60 s trial takes no waiting and
gives the same trace every run.

Thread-safety: the public methods may be called from any thread. They reach the loop only
through its :class:`~backend.control.requests.LoopRequests`: the running trial (an update with
immutable parameters plus its recorder) is swapped atomically, never mutated in place, so the
hot path takes no locks.

Safety: a render model the device cannot deliver (torque, joint range, bandwidth, or the
sampled-spring passivity bound at the loop period) is refused before its trial starts; zero
torque at start-up and until a trial is started; zero on any fault (latched until
``clear_faults``), on stale samples, on NaN, over the angle/velocity/current limits, and on
e-stop (latched until ``clear_estop``). The device's own watchdog zeroes the current if this
loop stops sending.
"""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Callable, Mapping

from backend.clock import NS_PER_S, REAL_CLOCK, Clock
from backend.control.assembly import (
    actuator_for,
    limits_for,
    supervisor_for,
    wait_first_sample,
)
from backend.control.errors import ControllerError as ControllerError
from backend.control.live import LiveDecimator, LiveFanout, LiveSubscription
from backend.control.loop import ControlLoop
from backend.control.requests import LoopRequests, Trial
from backend.control.settings import ControlSettings
from backend.control.status import ControllerStatus as ControllerStatus
from backend.control.telemetry import TrialRecorder, TrialRecording
from backend.control.timing import TimingSnapshot
from backend.control.two_interval import TwoIntervalPlan, two_interval_update
from backend.control.update import DeviceRender, HostRender, Update
from backend.hardware.device import Device, DeviceInfo
from backend.hardware.profile import DeviceProfile, ProfileError
from backend.hardware.realtime import make_current_thread_realtime
from backend.model import render
from backend.model.params import StickSlipParams
from backend.model.render import RenderModel, RenderModelError


def _component_columns(model: RenderModel, update: Update) -> tuple[str, ...]:
    """The per-component torque columns a trial records: one per component when the host
    renders it, none for the paper's crepitus-only model (its one torque is ``torque``, so its
    trace keeps the paper's columns) or on the device."""
    if isinstance(update, HostRender) and update.paper is None:
        return model.columns
    return ()


class Controller:
    """Drives one :class:`~backend.hardware.device.Device` at a fixed rate.

    Args:
        device: the device (not yet opened; ``start`` opens it).
        settings: loop rate, filters, limits; limits left None come from the device profile.
        clock: the loop's time; a :class:`~backend.clock.VirtualClock` to step it in tests.
    """

    def __init__(
        self, device: Device, settings: ControlSettings | None = None, clock: Clock = REAL_CLOCK
    ) -> None:
        self.device = device
        self.settings = s = settings if settings is not None else ControlSettings()
        self.clock = clock
        self.profile: DeviceProfile = s.profile or device.profile
        self.actuator = actuator_for(self.profile, s.torque_limit)
        #: What the device can deliver; trials' render models are validated against it.
        self.limits = limits_for(self.profile)
        self.supervisor = supervisor_for(self.profile, s)
        self.requests = LoopRequests()
        self.live = LiveFanout()
        self.device_info: DeviceInfo | None = None
        self._capacity = math.ceil(s.max_trial_s * s.rate_hz)
        self._lock = threading.Lock()
        self._loop: ControlLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._previous_switch_interval: float | None = None
        self._last_quality: Mapping[str, float] | None = None
        #: (renderer, rate [Hz]) of the running trial, else of the last one started.
        self._last_renderer: tuple[str, float] | None = None
        #: True once the loop thread runs with SCHED_FIFO (see ``realtime_priority``).
        self.realtime = False

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self, thread: bool = True) -> None:
        """Open the device, wait for its first sample and start the loop; torque is zero.

        With ``thread=False`` no thread runs: the caller steps the loop with :meth:`step` or
        :meth:`run_for` (tests, on a virtual clock). Raises :class:`ControllerError` if the
        device cannot be opened, its handshake does not match the profile (the message names
        the field), or no sample arrives in time.
        """
        with self._lock:
            if self._loop is not None:
                raise ControllerError("controller already running")
            try:
                self.device_info = self.device.open()
            except (OSError, RuntimeError, ProfileError, ValueError) as error:
                raise ControllerError(
                    f"cannot start the {self.device.kind} device: {error}"
                ) from error
            try:
                wait_first_sample(self.device, self.clock, self.settings.start_timeout_s)
            except ControllerError:
                self.device.close()
                raise
            s = self.settings
            live = LiveDecimator(s.live_rate_hz, s.live_batch, self.live, s.period_s)
            loop = ControlLoop(self.device, s, self.supervisor, self.requests, self.clock, live)
            self._loop = loop
            self._stop.clear()
            if not thread:
                loop.start()
                return
            if s.switch_interval_s is not None:
                self._previous_switch_interval = sys.getswitchinterval()
                sys.setswitchinterval(s.switch_interval_s)
            ready = threading.Event()
            self._thread = threading.Thread(
                target=self._run, args=(loop, ready), name="control-loop", daemon=True
            )
            self._thread.start()
            ready.wait(timeout=1.0)

    def _run(self, loop: ControlLoop, ready: threading.Event) -> None:
        priority = self.settings.realtime_priority
        if priority is not None:
            self.realtime = make_current_thread_realtime(priority)
        loop.start()
        ready.set()
        stop = self._stop
        while not stop.is_set():
            loop.tick()
        loop.close()

    def step(self, ticks: int = 1) -> None:
        """Run ``ticks`` loop periods in the calling thread (after ``start(thread=False)``)."""
        loop = self._stepped_loop()
        for _ in range(ticks):
            loop.tick()

    def run_for(self, seconds: float) -> None:
        """Run the loop in the calling thread until its clock has advanced ``seconds``."""
        loop = self._stepped_loop()
        end = self.clock.monotonic_ns() + round(seconds * NS_PER_S)
        while self.clock.monotonic_ns() < end:
            loop.tick()

    def _stepped_loop(self) -> ControlLoop:
        loop = self._loop
        if loop is None or self._thread is not None:
            raise ControllerError("step needs a controller started with start(thread=False)")
        return loop

    def stop(self) -> None:
        """Zero command, stop the loop, close the device. Idempotent."""
        with self._lock:
            loop, thread = self._loop, self._thread
            self._loop = self._thread = None
            self.requests.trial = None
            self._stop.set()
        if thread is not None:
            # Joined outside the lock: the loop may need it to latch a fault on its way out.
            thread.join(timeout=2.0)
        elif loop is not None:
            loop.close()
        if loop is not None:
            self.device.close()
        if self._previous_switch_interval is not None:
            sys.setswitchinterval(self._previous_switch_interval)
            self._previous_switch_interval = None
        self.live.close_all()

    def __enter__(self) -> Controller:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        thread = self._thread
        return self._loop is not None and (thread is None or thread.is_alive())

    # -- trials -------------------------------------------------------------------------------

    def start_trial(
        self, model: RenderModel | StickSlipParams | TwoIntervalPlan, trial_key: str
    ) -> None:
        """Start rendering ``model``; every component starts at rest (T = 0).

        A :class:`~backend.control.two_interval.TwoIntervalPlan` is a two-interval trial.
        A :class:`StickSlipParams` is the paper's crepitus-only model
        (:func:`backend.model.render.from_stick_slip`). The model is validated against the
        device profile at the loop period (:func:`backend.model.render.validate`) first. A
        device that renders itself renders the paper's crepitus-only model, after an upload of
        its parameters; any other model is rendered here on the host.

        Raises:
            ControllerError: not running, e-stopped, faulted, in a trial, an unsafe model (the
                message names the component and parameter), or a parameter the device refuses.
        """
        if isinstance(model, StickSlipParams):
            model = render.from_stick_slip(model)
        if not isinstance(model, RenderModel | TwoIntervalPlan):
            raise ControllerError(
                f"model must be a RenderModel or StickSlipParams, got {type(model).__name__}"
            )
        self._check_startable()
        if isinstance(model, TwoIntervalPlan):  # both models validated, on the host
            sign = self.profile.motor_sign
            two = two_interval_update(model, self._validate, self.actuator, sign)
            seconds = model.total_seconds + 1.0  # the whole trial is recorded, past max_trial_s
            return self._start_update((two, self.settings.rate_hz), trial_key, (), seconds)
        self._validate(model)
        update, rate = self._renderer(model)
        self._start_update((update, rate), trial_key, _component_columns(model, update))

    def _check_startable(self) -> None:
        if not self.running:
            raise ControllerError("controller is not running; start it first")
        refusal = self.requests.refusal()
        if refusal is not None:
            raise ControllerError(refusal)

    def _validate(self, model: RenderModel, which: str = "") -> None:
        try:
            render.validate(model, self.settings.period_s, self.limits)
        except RenderModelError as error:
            message = f"the {which}render model is unsafe on this device: {error}"
            raise ControllerError(message) from None

    def _start_update(
        self,
        renderer: tuple[Update, float],
        trial_key: str,
        columns: tuple[str, ...],
        seconds: float | None = None,
    ) -> None:
        """Put the trial in the loop's slot; it records ``max_trial_s`` or ``seconds`` [s]."""
        update, rate = renderer
        capacity = max(self._capacity, math.ceil((seconds or 0.0) * self.settings.rate_hz))
        limit = self.profile.min_new_sample_fraction
        recorder = TrialRecorder(trial_key, capacity, limit, update.renderer, rate, columns)
        refusal = self.requests.put(Trial(trial_key, update, recorder))
        if refusal is not None:
            raise ControllerError(refusal)
        self._last_renderer = (update.renderer, rate)

    def _renderer(self, model: RenderModel) -> tuple[Update, float]:
        """The update that renders ``model``: the device, if it renders and can hold the model
        (the paper's crepitus as RENDER_PARAMS, any other model as a component model), else
        the host. The device's refusal names the parameter."""
        device = self.device
        if device.renders_on_device and self.settings.renderer == "auto":
            params = render.paper_params(model)
            try:
                if params is not None:
                    device.upload_render_params(params)
                elif device.can_render(model):
                    device.upload_render_model(model)
                else:
                    return self._host(model)
            except (OSError, RuntimeError, ValueError) as error:
                raise ControllerError(f"the device refused the parameters: {error}") from error
            info = self.device_info
            rate = info.render_rate_hz if info is not None else 0.0
            return DeviceRender(), rate
        return self._host(model)

    def _host(self, model: RenderModel) -> tuple[Update, float]:
        return HostRender(model, self.actuator, self.profile.motor_sign), self.settings.rate_hz

    def end_trial(self) -> TrialRecording:
        """Torque to zero at once; return the trial's full-rate telemetry and quality.

        Also returns the recording of a trial a fault or e-stop cut, if not yet collected.
        """
        trial = self.requests.take()
        if trial is None:
            raise ControllerError("no trial is running")
        # The loop marks the trial closed the first tick it no longer sees it.
        thread = self._thread
        if thread is not None and thread.is_alive():
            trial.closed.wait(timeout=0.5)
        assert trial.recorder is not None
        recording = trial.recorder.recording(self.device.link_counters())
        self._last_quality = recording.quality
        return recording

    # -- safety -------------------------------------------------------------------------------

    def estop(self) -> None:
        """Latch an e-stop: zero torque from the next period, the device latches it too."""
        self.requests.estop()

    def clear_estop(self) -> None:
        """Release the e-stop latch (here and in the device); torque stays off until a trial."""
        self.requests.clear_estop()

    def clear_faults(self) -> None:
        """Clear latched faults here and in the device (explicit re-enable)."""
        self.requests.clear_faults()

    def add_fault_listener(self, callback: Callable[[str], None]) -> None:
        """``callback(reason)`` is called from the control thread when a fault or e-stop cuts a
        running trial. It must return at once."""
        self.requests.add_listener(callback)

    def subscribe(self, max_batches: int = 64) -> LiveSubscription:
        """A live stream of decimated samples (``live_rate_hz``, in ``live_batch`` batches)."""
        return self.live.subscribe(max_batches)

    # -- status -------------------------------------------------------------------------------

    def timing_snapshot(self) -> TimingSnapshot:
        loop = self._loop
        if loop is None:
            raise ControllerError("controller is not running; start it first")
        return loop.timing.snapshot()

    def status(self) -> ControllerStatus:
        loop = self._loop
        running = self.running
        timing = loop.timing.snapshot() if loop is not None else None
        trial = self.requests.trial
        link = self.device.link_counters()
        return ControllerStatus(
            device_kind=self.device.kind,
            connected=running and loop is not None and loop.connected(),
            running=running,
            torque_enabled=running and loop is not None and loop.torque_enabled,
            trial_key=trial.key if trial is not None else None,
            estopped=self.requests.estopped,
            faults=self.requests.faults,
            loop_rate_hz=timing.loop_rate_hz if timing else 0.0,
            lateness_p50_ms=timing.lateness_p50_ms if timing else 0.0,
            lateness_p99_ms=timing.lateness_p99_ms if timing else 0.0,
            lateness_max_ms=timing.lateness_max_ms if timing else 0.0,
            overruns=timing.overruns if timing else 0,
            period_histogram=timing.period_histogram if timing else (),
            link_bad_frames=link.bad_frames,
            link_crc_errors=link.crc_errors,
            last_trial_quality=self._last_quality,
            renderer=self._last_renderer[0] if self._last_renderer is not None else None,
            render_rate_hz=self._last_renderer[1] if self._last_renderer is not None else 0.0,
            trial_recorded_s=(
                trial.recorder.recorded_seconds()
                if trial is not None and trial.recorder is not None
                else 0.0
            ),
        )
