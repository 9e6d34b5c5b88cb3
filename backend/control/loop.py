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

from backend.clock import NS_PER_S, Clock
from backend.control.live import LiveDecimator, LiveSample
from backend.control.requests import LoopRequests, Trial
from backend.control.scheduler import DeadlineScheduler, SamplePhaseLock
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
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

    def start(self) -> None:
        """Put deadline 0 one period from now."""
        self.scheduler.start()

    def tick(self) -> None:
        """Sleep to the next deadline and run one period: read → update → write."""
        tick = self.scheduler.wait()
        now = tick.now
        period = self.timing.record(now, tick.lateness, tick.skipped)
        flags = _OVERRUN if tick.skipped > 0 else _NONE
        try:
            measured, flags = self.read(now, flags)
            output, enable, flags = self.update(measured, period, flags)
            self.write(measured, output, enable, flags)
        except Exception as error:  # the loop must never die holding a torque command
            self.requests.latch(f"internal_error: {type(error).__name__}: {error}")
            self.send(0.0, enable=False, sample_seq=0)

    def close(self) -> None:
        """Zero, disabled command; the current trial (if any) is closed."""
        self.send(0.0, enable=False, sample_seq=0)
        if self.trial is not None:
            self.close_trial(self.trial)
            self.trial = None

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
        # While the device renders, its render watchdog, not the host's 15 ms, bounds a gap.
        device_rendering = trial is not None and trial.update.renderer == "device"
        stale = self.supervisor.check_sample(sample, now, device_rendering)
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
        if sample.faults:
            flags = self._device_faults(sample, flags)
        if sample.seq == self.last_sample_seq:
            self.measured = previous._replace(now=now, new_sample=False, sample=sample)
            return self.measured, flags
        flags |= _NEW_SAMPLE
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
        self.measured = Measured(
            now,
            sample.device_time_us * 1e-6,
            sample.joint_angle,
            estimate.velocity,
            estimate.acceleration,
            True,
            sample,
        )
        return self.measured, flags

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
        fault = self.supervisor.check_motion(measured.phi, measured.phi_dot, measured.phi_ddot)
        if fault is not None:
            requests.latch(fault)
        trial = requests.trial
        if trial is not self.trial:
            if self.trial is not None:
                self.close_trial(self.trial)
            self.trial = trial
            if trial is not None:
                self.open_trial(trial)
        output, enable = ZERO_OUTPUT, False
        if trial is not None:
            if requests.estopped or requests.faults:
                self.stop_trial(trial, "e-stop" if requests.estopped else requests.faults[0])
            else:
                output = trial.update.update(measured, period)
                command_fault = self.supervisor.check_command(output.torque, output.current)
                if command_fault is not None:
                    requests.latch(command_fault)
                    self.stop_trial(trial, command_fault)
                    output = output._replace(current=0.0, torque_commanded=0.0)
                else:
                    enable = True
        if output.saturated:
            flags |= _SATURATED
        if requests.estopped:
            flags |= _ESTOPPED
        if requests.faults:
            flags |= _FAULTED
        if enable:
            flags |= _TORQUE_ENABLED
        return output, enable, flags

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

    def send(self, current: float, *, enable: bool, sample_seq: int) -> bool:
        """Send one command; False (and a latched fault) if the device refused it."""
        requests = self.requests
        self.seq += 1
        clearing = self.clear_ticks > 0
        if clearing:
            self.clear_ticks -= 1
        # seq, current_setpoint, enable, estop, clear_faults, sample_seq (positional: 1 kHz)
        command = Command(
            self.seq,
            current if enable else 0.0,
            enable,
            requests.estopped,
            clearing and not requests.estopped,
            sample_seq,
        )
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
        sample = measured.sample
        sample_seq = sample.seq if sample is not None else 0
        if not self.send(output.current, enable=enable, sample_seq=sample_seq):
            enable = False
            trial = self.trial
            if trial is not None and self.requests.trial is trial:
                faults = self.requests.faults
                self.stop_trial(trial, faults[-1] if faults else "device_write")
        current = output.current if enable else 0.0
        commanded = output.torque_commanded if enable else 0.0
        t = measured.t if sample is not None else 0.0
        trial = self.trial
        if trial is not None and trial.recorder is not None:
            recorder = trial.recorder
            recorder.count(measured.now, measured.new_sample, output.saturated)
            recorder.append(
                t,
                measured.phi,
                measured.phi_dot,
                output.theta,
                output.torque,
                commanded,
                current,
                output.phase,
                flags,
                output.torques,
            )
        live = self.live
        # Decimated on the device's time (which follows the loop's clock for the simulated
        # device), so browsers see samples evenly spaced in the time they were measured.
        if live is not None and sample is not None and live.due(t):
            # No trial, no crepitus: nothing is sticking (the model's idle state is a relaxed
            # stick, which a live view would otherwise shade).
            phase = output.phase if trial is not None else 0
            wall = self.clock.wall_time()
            live.offer(
                LiveSample(t, measured.phi, measured.phi_dot, output.torque, current, phase, wall)
            )

    def connected(self) -> bool:
        """A fresh sample arrived within the stale limit the loop applies now: the render
        watchdog while the device renders the trial, else the host's (read from any thread)."""
        sample = self.last_sample
        now = self.clock.monotonic_ns() / NS_PER_S
        trial = self.requests.trial
        limit = self.supervisor.stale_limit(trial is not None and trial.update.renderer == "device")
        return sample is not None and now - sample.host_time <= limit
