"""The control loop's body: ``tick`` = wait for the deadline → read → update → write.

* ``read`` takes the device's latest sample, runs the staleness and device-fault checks, and
  estimates φ̇ and φ̈ from the encoder (:class:`~backend.control.update.Measured`).
* ``update`` adopts or closes the trial in the request slot, checks the motion, and runs the
  trial's :class:`~backend.control.update.Update` when no fault or e-stop is latched.
* ``write`` sends the command (also the device's heartbeat), records the row and feeds the live
  stream.

Only the thread (or test) that steps the loop touches its state; other threads reach it only
through :class:`~backend.control.requests.LoopRequests`. Time comes from one
:class:`~backend.clock.Clock`, so a test steps the loop in virtual time.
"""

from __future__ import annotations

import math

from backend.clock import NS_PER_S, Clock
from backend.control.live import LiveDecimator, LiveSample
from backend.control.requests import LoopRequests, Trial
from backend.control.scheduler import DeadlineScheduler, SamplePhaseLock
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
from backend.control.telemetry import TrialRecorder
from backend.control.timing import LoopTiming
from backend.control.update import ZERO_OUTPUT, Measured, Output
from backend.hardware.device import Command, Device, DeviceFault, Sample
from backend.model.estimator import MotionEstimator

# The flag bits as plain ints: an IntFlag operation costs a call on the 1 kHz path.
_OVERRUN = int(ControlFlag.OVERRUN)
_NONE = int(ControlFlag.NONE)
_CLEARING = int(ControlFlag.CLEARING)
_STALE = int(ControlFlag.STALE)
_NEW_SAMPLE = int(ControlFlag.NEW_SAMPLE)
_DEVICE_FAULT = int(ControlFlag.DEVICE_FAULT)
_SATURATED = int(ControlFlag.SATURATED)
_ESTOPPED = int(ControlFlag.ESTOPPED)
_FAULTED = int(ControlFlag.FAULTED)
_TORQUE_ENABLED = int(ControlFlag.TORQUE_ENABLED)

_INF = float("inf")
_NEG_INF = -_INF
_new_tuple = tuple.__new__


def _finite_or_nan(limit: float) -> float:
    return limit if math.isfinite(limit) else math.nan


#: Ticks the clear flag is repeated, so one lost frame cannot swallow a clear.
CLEAR_TICKS = 5


class ControlLoop:
    """One device's fixed-rate loop. Not thread-safe: one thread (or a test) steps it.

    Args:
        device: an opened device with a first sample.
        settings: rate, filters, stale limit, live stream.
        supervisor: the limits enforced every tick.
        requests: what callers ask (trial slot, e-stop, faults, clears, listeners).
        clock: the time source of the scheduler and the staleness check.
        live: the live stream's decimator, or None for no live stream.
    """

    def __init__(
        self,
        device: Device,
        settings: ControlSettings,
        supervisor: SafetySupervisor,
        requests: LoopRequests,
        clock: Clock,
        live: LiveDecimator | None = None,
    ) -> None:
        self.device = device
        self.supervisor = supervisor
        self.requests = requests
        self.clock = clock
        self.live = live
        self.timing = LoopTiming(settings.period_s)
        self.scheduler = DeadlineScheduler(settings.period_s, clock=clock)
        self.phase_lock = (
            SamplePhaseLock(settings.period_s, settings.sample_phase_ms / 1000.0)
            if settings.lock_to_samples and device.streams_samples
            else None
        )
        self.estimator = MotionEstimator(
            settings.velocity_cutoff_hz, settings.acceleration_cutoff_hz
        )
        self.seq = 0
        self.last_sample_seq = -1
        self.last_device_us = -1
        self.measured = Measured(0.0, 0.0, 0.0, 0.0, 0.0, False, None)
        self.trial: Trial | None = None
        self.clear_seen = 0
        self.clear_ticks = 0
        self.clear_from_seq = 0
        #: True while the last command written asked for torque.
        self.torque_enabled = False
        self.last_sample: Sample | None = None
        # The supervisor's limits as the loop's first tests (each implies the check passes;
        # anything else is left to the supervisor's check, which gives the reason).
        self._stale_s = (
            supervisor.stale_limit(False) + 1e-9,
            supervisor.stale_limit(True) + 1e-9,
        )
        # (A limit that is not finite would let an infinite value pass: then NaN, which no
        # value passes, leaves every test to the supervisor.)
        self._joint_min = _finite_or_nan(supervisor.joint_min)
        self._joint_max = _finite_or_nan(supervisor.joint_max)
        self._velocity_max = _finite_or_nan(supervisor.velocity_limit)
        self._velocity_min = -self._velocity_max
        self._current_max = _finite_or_nan(supervisor.current_limit * (1.0 + 1e-9))
        self._current_min = -self._current_max
        #: The trial in the slot at the last read, whether the device renders it, and the
        #: stale limit that applies then (looked up again only when the slot changes).
        self._read_trial: Trial | None = None
        self._device_rendering = False
        self._stale_limit = self._stale_s[False]
        #: The recorder of ``self.trial`` (None without a trial or recording).
        self._recorder: TrialRecorder | None = None

    def start(self) -> None:
        """Put deadline 0 one period from now."""
        self.scheduler.start()

    def tick(self) -> None:
        """Sleep to the next deadline and run one period: read → update → write."""
        now, lateness, skipped = self.scheduler.next()
        period = self.timing.record(now, lateness, skipped)
        flags = _OVERRUN if skipped > 0 else _NONE
        try:
            measured, flags = self.read(now, flags)
            output, enable, flags = self.update(measured, period, flags)
            self.write(measured, output, enable, flags)
        except Exception as error:  # the loop must never die holding a torque command
            self.requests.latch(f"internal_error: {type(error).__name__}: {error}")
            self.send(0.0, False, 0)

    def close(self) -> None:
        """Zero, disabled command; the current trial (if any) is closed."""
        self.send(0.0, False, 0)
        if self.trial is not None:
            self.close_trial(self.trial)
            self._set_trial(None)

    # -- read ---------------------------------------------------------------------------------

    def read(self, now: float, flags: int) -> tuple[Measured, int]:
        """The latest sample, its checks and the motion estimate."""
        requests = self.requests
        if requests.clear_count != self.clear_seen:
            # A clear requested by a caller: send the clear flag for a few ticks, and ignore
            # device faults reported before the device applied it.
            self.clear_seen = requests.clear_count
            self.clear_ticks = CLEAR_TICKS
            self.clear_from_seq = self.seq + 1
        if self.clear_ticks:
            flags |= _CLEARING
        sample = self.device.read_sample()
        trial = requests.trial
        if trial is not self._read_trial:
            # While the device renders, its render watchdog, not the host's 15 ms, bounds a gap.
            self._read_trial = trial
            rendering = trial is not None and trial.update.renderer == "device"
            self._device_rendering = rendering
            self._stale_limit = self._stale_s[rendering]
        # check_sample's own test, made here first: only a stale or missing sample costs the call
        if sample is None or now - sample[8] > self._stale_limit:  # sample.host_time
            stale = self.supervisor.check_sample(sample, now, self._device_rendering)
            if stale is not None:
                flags |= _STALE
                # During a trial a stale link zeroes the command and latches a fault. Between
                # trials the command is zero anyway: the gap shows as `connected: False` and a
                # STALE flag, but a host hiccup between trials does not leave the lab faulted.
                if trial is not None:
                    requests.latch(stale)
        previous = self.measured
        if sample is None:
            self.measured = previous._replace(now=now, new_sample=False, sample=None)
            return self.measured, flags
        self.last_sample = sample
        seq, device_us, _, angle, _, _, faults, _, host_time = sample[:9]
        if faults:
            flags = self._device_faults(sample, flags)
        if seq == self.last_sample_seq:
            self.measured = previous._replace(now=now, new_sample=False, sample=sample)
            return self.measured, flags
        flags |= _NEW_SAMPLE
        last_us = self.last_device_us
        dt_device = (device_us - last_us) * 1e-6 if last_us >= 0 else 0.0
        self.last_sample_seq = seq
        self.last_device_us = device_us
        if self.phase_lock is not None:
            self.scheduler.shift(self.phase_lock.correction(now - host_time))
        velocity, acceleration = self.estimator.rates(angle, dt_device)
        # Measured(now, t, phi, phi_dot, phi_ddot, new_sample, sample), built as the tuple it is
        self.measured = measured = _new_tuple(
            Measured, (now, device_us * 1e-6, angle, velocity, acceleration, True, sample)
        )
        return measured, flags

    def _device_faults(self, sample: Sample, flags: int) -> int:
        """A sample reporting faults (``sample.faults`` not 0): flag, latch, note an e-stop."""
        requests = self.requests
        applied_clear = sample.last_command_seq >= self.clear_from_seq
        if applied_clear or self.clear_from_seq == 0:
            flags |= _DEVICE_FAULT
            if (
                sample.faults & DeviceFault.ESTOP
                and not requests.estopped
                and requests.clear_count == self.clear_seen  # not a clear racing this tick
            ):
                requests.estopped = True  # e-stop from the device itself (button)
            fault = self.supervisor.check_device(sample.faults)
            if fault is not None:
                requests.latch(fault)
        return flags

    # -- update -------------------------------------------------------------------------------

    def update(self, measured: Measured, period: float, flags: int) -> tuple[Output, bool, int]:
        """Check the motion, follow the trial slot and run the trial's update if allowed."""
        requests = self.requests
        _, _, phi, phi_dot, phi_ddot, _, _ = measured
        # check_motion's limits tested here first: only a motion outside them costs the call
        if not (
            self._joint_min <= phi <= self._joint_max
            and self._velocity_min <= phi_dot <= self._velocity_max
            and _NEG_INF < phi_ddot < _INF
        ):
            fault = self.supervisor.check_motion(phi, phi_dot, phi_ddot)
            if fault is not None:
                requests.latch(fault)
        trial = requests.trial
        if trial is not self.trial:
            if self.trial is not None:
                self.close_trial(self.trial)
            self._set_trial(trial)
            if trial is not None:
                self.open_trial(trial)
        output, enable = ZERO_OUTPUT, False
        if trial is not None:
            if requests.estopped or requests.faults:
                self.stop_trial(trial, "e-stop" if requests.estopped else requests.faults[0])
            else:
                output = trial.update.update(measured, period)
                current, torque = output[0], output[1]
                if self._current_min <= current <= self._current_max and _NEG_INF < torque < _INF:
                    enable = True  # check_command's limits, tested here first
                else:
                    enable = self._command_checked(trial, torque, current)
                    if not enable:
                        output = output._replace(current=0.0, torque_commanded=0.0)
        if output[5]:  # saturated
            flags |= _SATURATED
        if requests.estopped:
            flags |= _ESTOPPED
        if requests.faults:
            flags |= _FAULTED
        if enable:
            flags |= _TORQUE_ENABLED
        return output, enable, flags

    def _set_trial(self, trial: Trial | None) -> None:
        """The trial the loop runs from now (and its recorder)."""
        self.trial = trial
        self._recorder = trial.recorder if trial is not None else None

    def _command_checked(self, trial: Trial, torque: float, current: float) -> bool:
        """The supervisor's command check; a fault latches and cuts ``trial`` (False)."""
        command_fault = self.supervisor.check_command(torque, current)
        if command_fault is None:
            return True
        self.requests.latch(command_fault)
        self.stop_trial(trial, command_fault)
        return False

    def open_trial(self, trial: Trial) -> None:
        """The first tick of a trial: note the link counters, start a device renderer."""
        if trial.recorder is not None:
            trial.recorder.link_start = self.device.link_counters()
        if trial.update.renderer == "device":
            self.device.start_render()

    def close_trial(self, trial: Trial) -> None:
        """The first tick without the trial: stop a device renderer, close the recording."""
        self._stop_render(trial)
        if trial.recorder is not None:
            trial.recorder.link_end = self.device.link_counters()
        trial.closed.set()

    def stop_trial(self, trial: Trial, reason: str) -> None:
        """A fault or e-stop cuts the running trial."""
        self._stop_render(trial)
        self.requests.cut(trial, reason)

    def _stop_render(self, trial: Trial) -> None:
        """Tell the device to stop rendering ``trial``, once (a cut trial closes later too)."""
        if trial.update.renderer == "device" and not trial.render_stopped:
            trial.render_stopped = True
            self.device.stop_render()

    # -- write --------------------------------------------------------------------------------

    def send(self, current: float, enable: bool, sample_seq: int) -> bool:
        """Send one command; False (and a latched fault) if the device refused it."""
        requests = self.requests
        self.seq = seq = self.seq + 1
        clearing = self.clear_ticks > 0
        if clearing:
            self.clear_ticks -= 1
        estopped = requests.estopped
        # Command(seq, current_setpoint, enable, estop, clear_faults, sample_seq), built as the
        # tuple it is (the NamedTuple's constructor costs a microsecond a tick)
        setpoint = current if enable else 0.0
        clear = clearing and not estopped
        command = _new_tuple(Command, (seq, setpoint, enable, estopped, clear, sample_seq))
        try:
            self.device.write_command(command)
        except (OSError, RuntimeError) as error:
            self.torque_enabled = False
            requests.latch(f"device_write: {error}")
            return False
        self.torque_enabled = enable
        return True

    def write(self, measured: Measured, output: Output, enable: bool, flags: int) -> None:
        """Command, record the row, feed the live stream."""
        now, t, phi, phi_dot, _, new_sample, sample = measured
        current, torque, commanded, theta, phase, saturated, torques = output
        if not self.send(current, enable, sample[0] if sample is not None else 0):
            enable = False
            trial = self.trial
            if trial is not None and self.requests.trial is trial:
                faults = self.requests.faults
                self.stop_trial(trial, faults[-1] if faults else "device_write")
        if not enable:
            current = commanded = 0.0
        if sample is None:
            t = 0.0
        recorder = self._recorder
        if recorder is not None:
            # t, phi, phi_dot, theta, torque, torque_commanded, command, phase, flags; then
            # the loop time, new sample and saturated for the quality counts
            row = (t, phi, phi_dot, theta, torque, commanded, current, phase, flags, now,
                   new_sample, saturated)  # fmt: skip
            recorder.record(row, torques)
        live = self.live
        # Decimated on the device's time (which follows the loop's clock for the simulated
        # device), so browsers see samples evenly spaced in the time they were measured. The
        # decimator's quiet window is tested first: the ticks between kept ones skip the call.
        if (
            live is not None
            and sample is not None
            and not live.quiet_from <= t < live.quiet_until
            and live.due(t)
        ):
            # No trial, no crepitus: nothing is sticking (the model's idle state is a relaxed
            # stick, which a live view would otherwise shade).
            if self.trial is None:
                phase = 0
            wall = self.clock.wall_time()
            live.offer(LiveSample(t, phi, phi_dot, torque, current, phase, wall))

    def connected(self) -> bool:
        """A fresh sample arrived within the stale limit the loop applies now: the render
        watchdog while the device renders the trial, else the host's (read from any thread)."""
        sample = self.last_sample
        now = self.clock.monotonic_ns() / NS_PER_S
        trial = self.requests.trial
        limit = self.supervisor.stale_limit(trial is not None and trial.update.renderer == "device")
        return sample is not None and now - sample.host_time <= limit
