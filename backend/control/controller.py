"""The real-time controller: a fixed-rate read → update → write loop in its own thread.

Each period (1 ms by default) the loop reads the latest device sample, runs the safety
supervisor, estimates φ̇ and φ̈ from the encoder, steps the crepitus model with the *measured*
period, turns the presented torque T into a current (−T + gear-friction compensation →
saturation → current), and writes the command — the device's heartbeat. It sleeps to the next
absolute deadline.

Thread-safety: the public methods may be called from any thread. The loop reads shared state by
single reference loads: the running trial (an immutable parameter set plus its recorder) is
swapped atomically, never mutated in place, so the hot path takes no locks. Faults and e-stop
requests are latched by plain assignments; a small lock only serialises the callers.

Safety: zero torque at start-up and until a trial is started; zero on any fault (latched until
``clear_faults``), on stale samples, on NaN, over the angle/velocity/current limits, and on
e-stop (latched until ``clear_estop``). The device's own watchdog zeroes the current if this
loop stops sending.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from backend.control.scheduler import DeadlineScheduler, SamplePhaseLock
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
from backend.control.telemetry import (
    LiveBroadcaster,
    LiveSample,
    LiveSubscription,
    TrialRecorder,
    TrialRecording,
)
from backend.control.timing import LoopTiming, TimingSnapshot
from backend.hardware.device import Command, Device, DeviceFault, DeviceInfo, Sample
from backend.hardware.profile import DeviceProfile, ProfileError, load_profile
from backend.hardware.realtime import make_current_thread_realtime
from backend.model import stick_slip
from backend.model.actuator import (
    ActuatorChain,
    GearFrictionCompensation,
    TorqueSaturation,
    TorqueToCurrent,
)
from backend.model.estimator import MotionEstimator
from backend.model.params import StickSlipParams

#: Ticks the clear flag is repeated, so one lost frame cannot swallow a clear.
_CLEAR_TICKS = 5


class ControllerError(RuntimeError):
    """A request the controller refuses (not running, e-stopped, faulted, no trial, ...)."""


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """A snapshot of the controller, safe to serialise. Lateness in ms.

    ``period_histogram`` pairs each bin's upper edge [ms] with its count since start.
    """

    device_kind: str
    connected: bool
    running: bool
    torque_enabled: bool
    trial_key: str | None
    estopped: bool
    faults: tuple[str, ...]
    loop_rate_hz: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    overruns: int
    period_histogram: tuple[tuple[float, int], ...]


@dataclass(eq=False)
class _Trial:
    """A running trial as the loop sees it: immutable parameters and its own recorder."""

    params: StickSlipParams
    key: str
    recorder: TrialRecorder
    closed: threading.Event = field(default_factory=threading.Event)
    cut_reason: str | None = None


class Controller:
    """Drives one :class:`~backend.hardware.device.Device` at a fixed rate.

    Args:
        device: the device (not yet opened; ``start`` opens it).
        settings: loop rate, filters, limits; defaults from the device profile.
    """

    def __init__(self, device: Device, settings: ControlSettings | None = None) -> None:
        self.device = device
        self.settings = settings if settings is not None else ControlSettings()
        s = self.settings
        profile = s.profile or getattr(device, "profile", None)
        if not isinstance(profile, DeviceProfile):
            profile = load_profile()
        self.profile: DeviceProfile = profile
        torque_limit = s.torque_limit if s.torque_limit is not None else profile.torque_limit
        self.actuator = ActuatorChain(
            compensation=GearFrictionCompensation(
                friction_torque=profile.gear_friction, gain=profile.compensation_gain
            ),
            saturation=TorqueSaturation(limit=torque_limit),
            conversion=TorqueToCurrent(
                gear_ratio=profile.gear_ratio,
                torque_constant=profile.torque_constant,
                efficiency=profile.gear_efficiency,
            ),
        )
        self.supervisor = SafetySupervisor(
            current_limit=s.current_limit if s.current_limit is not None else profile.current_limit,
            joint_min=s.joint_min if s.joint_min is not None else profile.joint_min,
            joint_max=s.joint_max if s.joint_max is not None else profile.joint_max,
            velocity_limit=(
                s.velocity_limit if s.velocity_limit is not None else profile.velocity_limit
            ),
            stale_s=s.stale_sample_ms / 1000.0,
        )
        self.device_info: DeviceInfo | None = None
        self.timing = LoopTiming(s.period_s)
        self.live = LiveBroadcaster(round(s.rate_hz / s.live_rate_hz), s.live_batch)
        self._capacity = math.ceil(s.max_trial_s * s.rate_hz)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._loop_ready = threading.Event()
        self._listeners: tuple[Callable[[str], None], ...] = ()
        # State shared with the loop: replaced by assignment, read by single loads.
        self._trial: _Trial | None = None
        self._cut: _Trial | None = None
        self._faults: tuple[str, ...] = ()
        self._estopped = False
        self._clear_request = 0  # incremented by callers; the loop acknowledges
        self._torque_enabled = False
        self._last_sample: Sample | None = None
        self._previous_switch_interval: float | None = None
        #: True once the loop thread runs with SCHED_FIFO (see ``realtime_priority``).
        self.realtime = False

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> None:
        """Open the device, wait for its first sample and start the loop; torque is zero.

        Raises :class:`ControllerError` if the device cannot be opened, its handshake does not
        match the profile (the message names the field), or no sample arrives in time.
        """
        with self._lock:
            if self._thread is not None:
                raise ControllerError("controller already running")
            try:
                self.device_info = self.device.open()
            except (OSError, RuntimeError, ProfileError, ValueError) as error:
                raise ControllerError(
                    f"cannot start the {self.device.kind} device: {error}"
                ) from error
            deadline = time.monotonic() + self.settings.start_timeout_s
            while self.device.read_sample() is None:
                if time.monotonic() > deadline:
                    self.device.close()
                    raise ControllerError(
                        f"no sample from the {self.device.kind} device within "
                        f"{self.settings.start_timeout_s} s"
                    )
                time.sleep(0.001)
            if self.settings.switch_interval_s is not None:
                self._previous_switch_interval = sys.getswitchinterval()
                sys.setswitchinterval(self.settings.switch_interval_s)
            self._stop.clear()
            self._loop_ready.clear()
            self._thread = threading.Thread(target=self._run, name="control-loop", daemon=True)
            self._thread.start()
            self._loop_ready.wait(timeout=1.0)

    def stop(self) -> None:
        """Zero command, join the loop, close the device. Idempotent."""
        with self._lock:
            thread = self._thread
            self._thread = None
            self._trial = None
            self._stop.set()
        if thread is not None:
            # Joined outside the lock: the loop may need it to latch a fault on its way out.
            thread.join(timeout=2.0)
            self.device.close()
            if self._previous_switch_interval is not None:
                sys.setswitchinterval(self._previous_switch_interval)
                self._previous_switch_interval = None
        self._torque_enabled = False
        self.live.close_all()

    def __enter__(self) -> Controller:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()

    # -- trials -------------------------------------------------------------------------------

    def start_trial(self, params: StickSlipParams, trial_key: str) -> None:
        """Start rendering ``params``; the model starts stuck with a relaxed spring (T = 0).

        Raises :class:`ControllerError` if not running, e-stopped, faulted or in a trial.
        """
        if not isinstance(params, StickSlipParams):
            raise ControllerError(f"params must be a StickSlipParams, got {type(params).__name__}")
        with self._lock:
            if self._thread is None or not self._thread.is_alive():
                raise ControllerError("controller is not running; start it first")
            if self._estopped:
                raise ControllerError("e-stop is latched; clear it before starting a trial")
            if self._faults:
                raise ControllerError(
                    f"faults latched ({'; '.join(self._faults)}); clear them first"
                )
            if self._trial is not None:
                raise ControllerError(f"trial {self._trial.key!r} is running; end it first")
            self._cut = None
            self._trial = _Trial(params, trial_key, TrialRecorder(trial_key, self._capacity))

    def end_trial(self) -> TrialRecording:
        """Torque to zero at once; return the trial's full-rate telemetry.

        Also returns the recording of a trial a fault or e-stop cut, if not yet collected.
        """
        with self._lock:
            trial = self._trial
            if trial is not None:
                self._trial = None
            else:
                trial = self._cut
                if trial is None:
                    raise ControllerError("no trial is running")
            self._cut = None
        # The loop marks the trial closed the first tick it no longer sees it.
        thread = self._thread
        if thread is not None and thread.is_alive():
            trial.closed.wait(timeout=0.5)
        return trial.recorder.recording()

    # -- safety -------------------------------------------------------------------------------

    def estop(self) -> None:
        """Latch an e-stop: zero torque from the next period, the device latches it too."""
        self._estopped = True

    def clear_estop(self) -> None:
        """Release the e-stop latch (here and in the device); torque stays off until a trial."""
        with self._lock:
            self._estopped = False
            self._clear_request += 1

    def clear_faults(self) -> None:
        """Clear latched faults here and in the device (explicit re-enable)."""
        with self._lock:
            self._faults = ()
            self._clear_request += 1

    def add_fault_listener(self, callback: Callable[[str], None]) -> None:
        """``callback(reason)`` is called from the control thread when a fault or e-stop cuts a
        running trial. It must return at once."""
        with self._lock:
            self._listeners = (*self._listeners, callback)

    def subscribe(self, max_batches: int = 64) -> LiveSubscription:
        """A live stream of decimated samples (``live_rate_hz``, in ``live_batch`` batches)."""
        return self.live.subscribe(max_batches)

    # -- status -------------------------------------------------------------------------------

    def timing_snapshot(self) -> TimingSnapshot:
        return self.timing.snapshot()

    def status(self) -> ControllerStatus:
        timing = self.timing.snapshot()
        thread = self._thread
        sample = self._last_sample
        running = thread is not None and thread.is_alive()
        connected = (
            running
            and sample is not None
            and time.monotonic() - sample.host_time <= self.supervisor.stale_s
        )
        trial = self._trial
        return ControllerStatus(
            device_kind=self.device.kind,
            connected=connected,
            running=running,
            torque_enabled=self._torque_enabled,
            trial_key=trial.key if trial is not None else None,
            estopped=self._estopped,
            faults=self._faults,
            loop_rate_hz=timing.loop_rate_hz,
            lateness_p50_ms=timing.lateness_p50_ms,
            lateness_p99_ms=timing.lateness_p99_ms,
            lateness_max_ms=timing.lateness_max_ms,
            overruns=timing.overruns,
            period_histogram=timing.period_histogram,
        )

    # -- the loop -----------------------------------------------------------------------------

    def _latch(self, reason: str) -> None:
        """Latch a fault; one entry per kind (the text before the first colon)."""
        kind = reason.split(":", 1)[0]
        if all(existing.split(":", 1)[0] != kind for existing in self._faults):
            with self._lock:
                self._faults = (*self._faults, reason)

    def _run(self) -> None:
        priority = self.settings.realtime_priority
        if priority is not None:
            self.realtime = make_current_thread_realtime(priority)
        body = _LoopBody(self)
        self._loop_ready.set()
        body.run()


class _LoopBody:
    """The loop's private state (only the control thread touches it)."""

    def __init__(self, controller: Controller) -> None:
        self.c = controller
        s = controller.settings
        self.scheduler = DeadlineScheduler(s.period_s)
        streams = bool(getattr(controller.device, "streams_samples", False))
        self.phase_lock = (
            SamplePhaseLock(s.period_s, s.sample_phase_ms / 1000.0)
            if s.lock_to_samples and streams
            else None
        )
        self.estimator = MotionEstimator(s.velocity_cutoff_hz, s.acceleration_cutoff_hz)
        self.seq = 0
        self.last_sample_seq = -1
        self.last_device_us = -1
        self.phi = 0.0
        self.phi_dot = 0.0
        self.phi_ddot = 0.0
        self.trial: _Trial | None = None
        self.state = stick_slip.initial_state()
        self.clear_seen = 0
        self.clear_ticks = 0
        self.clear_from_seq = 0
        self.motor_sign = controller.profile.motor_sign
        self.saturation = controller.actuator.saturation.limit

    def run(self) -> None:
        c = self.c
        scheduler = self.scheduler
        timing = c.timing
        stop = c._stop
        scheduler.start()
        while not stop.is_set():
            tick = scheduler.wait()
            period = timing.record(tick.now, tick.lateness, tick.skipped)
            try:
                self.step(tick.now, period, tick.skipped > 0)
            except Exception as error:  # the loop must never die holding a torque command
                c._latch(f"internal_error: {type(error).__name__}: {error}")
                self.write(0.0, enable=False, sample_seq=0)
        self.write(0.0, enable=False, sample_seq=0)
        if self.trial is not None:
            self.trial.closed.set()

    def write(self, current: float, *, enable: bool, sample_seq: int) -> bool:
        """Send one command; False (and a latched fault) if the device refused it."""
        c = self.c
        self.seq += 1
        clearing = self.clear_ticks > 0
        if clearing:
            self.clear_ticks -= 1
        command = Command(
            seq=self.seq,
            current_setpoint=current if enable else 0.0,
            enable=enable,
            estop=c._estopped,
            clear_faults=clearing and not c._estopped,
            sample_seq=sample_seq,
        )
        try:
            c.device.write_command(command)
        except (OSError, RuntimeError) as error:
            c._torque_enabled = False
            c._latch(f"device_write: {error}")
            return False
        c._torque_enabled = enable
        return True

    def step(self, now: float, period: float, overrun: bool) -> None:
        c = self.c
        supervisor = c.supervisor
        flags = ControlFlag.NONE
        if overrun:
            flags |= ControlFlag.OVERRUN
        # A clear requested by a caller: send the clear flag for a few ticks, and ignore device
        # faults reported before the device applied it.
        request = c._clear_request
        if request != self.clear_seen:
            self.clear_seen = request
            self.clear_ticks = _CLEAR_TICKS
            self.clear_from_seq = self.seq + 1
        if self.clear_ticks:
            flags |= ControlFlag.CLEARING

        sample = c.device.read_sample()
        stale = supervisor.check_sample(sample, now)
        fault = None
        sample_seq = 0
        if stale is not None:
            flags |= ControlFlag.STALE
            # During a trial a stale link zeroes the command and latches a fault. While no trial
            # runs the command is zero anyway: the gap shows as `connected: False` and a STALE
            # flag, but a host hiccup between trials does not leave the lab faulted.
            if c._trial is not None:
                fault = stale
        if sample is not None:
            c._last_sample = sample
            sample_seq = sample.seq
            applied_clear = sample.last_command_seq >= self.clear_from_seq
            if sample.faults and (applied_clear or self.clear_from_seq == 0):
                flags |= ControlFlag.DEVICE_FAULT
                if (
                    sample.faults & DeviceFault.ESTOP
                    and not c._estopped
                    and c._clear_request == self.clear_seen  # not a clear racing this tick
                ):
                    c._estopped = True  # e-stop from the device itself (button)
                fault = fault or supervisor.check_device(sample.faults)
            if sample.seq != self.last_sample_seq:
                flags |= ControlFlag.NEW_SAMPLE
                dt_device = (
                    (sample.device_time_us - self.last_device_us) * 1e-6
                    if self.last_device_us >= 0
                    else 0.0
                )
                self.last_sample_seq = sample.seq
                self.last_device_us = sample.device_time_us
                if self.phase_lock is not None:
                    self.scheduler.shift(self.phase_lock.correction(now - sample.host_time))
                estimate = self.estimator.update(sample.joint_angle, dt_device)
                self.phi = sample.joint_angle
                self.phi_dot, self.phi_ddot = estimate.velocity, estimate.acceleration
        phi, phi_dot, phi_ddot = self.phi, self.phi_dot, self.phi_ddot
        if fault is None:
            fault = supervisor.check_motion(phi, phi_dot, phi_ddot)
        if fault is not None:
            c._latch(fault)

        trial = c._trial
        if trial is not self.trial:
            if self.trial is not None:
                self.trial.closed.set()
            self.trial = trial
            self.state = stick_slip.initial_state(
                phi if math.isfinite(phi) else 0.0,
                phi_dot if math.isfinite(phi_dot) else 0.0,
            )
        torque = 0.0
        current = 0.0
        enable = False
        if trial is not None:
            if c._estopped or c._faults:
                self.cut(trial, "e-stop" if c._estopped else c._faults[0])
            else:
                self.state, torque = stick_slip.step(
                    trial.params, self.state, phi, phi_dot, phi_ddot, period
                )
                joint_torque = c.actuator.joint_torque(torque, phi_dot)
                if abs(joint_torque) >= self.saturation:
                    flags |= ControlFlag.SATURATED
                current = self.motor_sign * c.actuator.conversion.current(joint_torque)
                command_fault = supervisor.check_command(torque, current)
                if command_fault is not None:
                    c._latch(command_fault)
                    self.cut(trial, command_fault)
                    current = 0.0
                else:
                    enable = True
        if c._estopped:
            flags |= ControlFlag.ESTOPPED
        if c._faults:
            flags |= ControlFlag.FAULTED
        if enable:
            flags |= ControlFlag.TORQUE_ENABLED
        if not self.write(current, enable=enable, sample_seq=sample_seq):
            current = 0.0
            if trial is not None and c._trial is trial:
                self.cut(trial, c._faults[-1] if c._faults else "device_write")

        t = sample.device_time_us * 1e-6 if sample is not None else 0.0
        if trial is not None:
            trial.recorder.append(
                t,
                phi,
                phi_dot,
                self.state.theta,
                torque,
                current if enable else 0.0,
                int(self.state.phase),
                int(flags),
            )
        live = c.live
        if live.wants_sample():
            live.offer(
                LiveSample(
                    t,
                    phi,
                    phi_dot,
                    torque,
                    current if enable else 0.0,
                    # No trial, no crepitus: nothing is sticking (the model's idle state is a
                    # relaxed stick, which a live view would otherwise shade).
                    int(self.state.phase) if trial is not None else 0,
                    time.time(),
                )
            )

    def cut(self, trial: _Trial, reason: str) -> None:
        """A fault or e-stop ends a running trial: keep it for ``end_trial``, tell listeners."""
        c = self.c
        if c._trial is not trial:
            return
        trial.cut_reason = reason
        with c._lock:
            if c._trial is trial:
                c._trial = None
                c._cut = trial
        for listener in c._listeners:
            try:
                listener(reason)
            except Exception as error:  # a listener bug must not stop the loop
                c._latch(f"listener_error: {type(error).__name__}: {error}")
