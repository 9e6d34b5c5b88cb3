"""The in-process simulated device: the virtual knee and its firmware, the embedded default.

Not to be confused with the firmware *emulator* (``firmware_pty.py``, the same C firmware
behind a pseudo-terminal, reached over the real serial path by ``emulator_device.py``). The
physics runs at a fine internal step (250 µs) and is advanced to the device's
:class:`~backend.clock.Clock` on every read and write, so the controller sees a plant moving in
(real or virtual) time, not a copy of itself. The same C firmware as the emulator's
(:class:`~backend.hardware.firmware_board.FirmwareBoard`) provides the watchdog, the e-stop
latch and the fault latch.

A written command is queued with its device time and applied there by the next read, in the
same library call as the read (``cr_sim_command_read``): one call per control period instead
of two. Anything else that uses the board (``core``, ``close``) applies the queue first, so what
anyone sees is what applying each command when written would give, to the bit
(``tests/hardware/test_sim_device.py``).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Final

from mypy_extensions import mypyc_attr

from backend.clock import REAL_CLOCK, Clock
from backend.hardware.device import Command, DeviceError, DeviceInfo, LinkCounters, Sample
from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.profile import DeviceProfile, load_profile
from backend.hardware.profiled_knee import KneeTruth, build_firmware
from backend.hardware.protocol import CommandFlag, CommandMessage, HelloRequest
from backend.model.drive import Trajectory, VirtualHand

#: Longest stretch of physics run in one catch-up; beyond it simulated time skips [µs].
MAX_CATCH_UP_US: Final = 20_000
# The COMMAND flag bits as plain ints (an IntFlag operation costs a call on the 1 kHz path).
_ENABLE: Final = int(CommandFlag.ENABLE)
_ESTOP: Final = int(CommandFlag.ESTOP)
_CLEAR_FAULTS: Final = int(CommandFlag.CLEAR_FAULTS)
_new_tuple: Final = tuple.__new__
_PI: Final = math.pi
# read_sample builds a Sample as the tuple it is, with the defaults of the fields after
# host_time (the device-rendering ones) written out: a field added to Sample goes there too.
if Sample._fields[9:] != ("torque", "phase", "slip_events", "theta") or tuple(
    Sample._field_defaults.values()
) != (None, None, 0, None):
    raise RuntimeError("Sample's fields changed: update SimulatedDevice.read_sample")
#: Commands queued without a read before they are applied at once.
_MAX_PENDING: Final = 64


@mypyc_attr(allow_interpreted_subclasses=True)  # tests and benchmarks wrap it
class SimulatedDevice:
    """A :class:`~backend.hardware.device.Device` backed by the simulated knee.

    Args:
        profile: the dummy's profile (the same file the emulator reads); default profile if None.
        drive: what moves the leg; a :class:`VirtualHand` by default.
        truth: where the simulated dummy differs from its profile.
        clock: the time the physics follows (a :class:`~backend.clock.VirtualClock` in tests).

    Thread-safe: a lock guards the physics (the control thread and a status reader may call).
    """

    def __init__(
        self,
        profile: DeviceProfile | None = None,
        drive: VirtualHand | Trajectory | None = None,
        truth: KneeTruth | None = None,
        clock: Clock = REAL_CLOCK,
    ) -> None:
        self.clock = clock
        self.profile = profile if profile is not None else load_profile()
        self._drive = drive
        self._truth = truth
        self._board: FirmwareBoard = build_firmware(self.profile, drive, truth)
        #: Commands written, not yet applied to the board: ((seq, set-point [A], flags,
        #: sample_seq), device time [µs] when written). The next read applies them first,
        #: each with the ticks up to its own time, as if applied when written (one command
        #: and the read in one library call); any other use of the board applies them first.
        self._pending: deque[tuple[tuple[int, float, int, int], int]] = deque()
        self._lock = threading.Lock()
        self._t0_ns = 0
        self._angle: tuple[int, float, float] = (1, 1.0, 0.0)
        self._open = False

    @property
    def core(self) -> FirmwareBoard:
        """The C firmware on its board, with every command written so far applied."""
        with self._lock:
            self._apply_pending()
            return self._board

    @property
    def kind(self) -> str:
        return "sim"

    @property
    def streams_samples(self) -> bool:
        """False: a sample is computed on each read, not sent on the device's own clock."""
        return False

    @property
    def renders_on_device(self) -> bool:
        """False: the host renders the model (the reference renderer)."""
        return False

    def link_counters(self) -> LinkCounters:
        """No link, so nothing is ever lost: all zeros."""
        return LinkCounters()

    def upload_render_params(self, params: object) -> None:
        raise DeviceError("the simulated device does not render on the device; render on the host")

    def can_render(self, model: object) -> bool:
        """False: the simulated device never renders on the device (the host renders)."""
        return False

    def upload_render_model(self, model: object) -> None:
        raise DeviceError(
            "the simulated device does not render component models on the device; render on "
            "the host"
        )

    def start_render(self) -> None:
        raise DeviceError("the simulated device does not render on the device; render on the host")

    def stop_render(self) -> None:
        """Nothing renders here; the output is already the host's command."""

    def open(self) -> DeviceInfo:
        with self._lock:
            self._board = build_firmware(self.profile, self._drive, self._truth)
            self._pending.clear()
            self._t0_ns = self.clock.monotonic_ns()
            profile = self.profile
            # counts_to_angle's constants: encoder sign, counts per joint turn, joint zero [rad]
            self._angle = (
                profile.encoder_sign,
                profile.counts_per_rev * profile.gear_ratio,
                profile.joint_zero,
            )
            self._open = True
            hello = self._board.handle_hello_request(HelloRequest(0, self.profile.watchdog_ms), 0)
        return DeviceInfo(
            device_id=hello.device_id,
            firmware_version=".".join(str(part) for part in hello.firmware_version),
            counts_per_rev=hello.counts_per_rev,
            gear_ratio=hello.gear_ratio,
            current_limit=hello.current_limit,
            protocol_version=0,
            watchdog_ms=hello.watchdog_ms,
        )

    def close(self) -> None:
        with self._lock:
            if self._open:
                self._apply_pending()
                self._board.handle_command(CommandMessage(0, 0.0, 0, 0), self._now_us())
            self._open = False
            self._pending.clear()

    def _now_us(self) -> int:
        return (self.clock.monotonic_ns() - self._t0_ns) // 1000

    def _catch_up(self, now_us: int) -> None:
        """Beyond ``MAX_CATCH_UP_US`` behind, skip the physics (the core's ticks still run)."""
        board = self._board
        if now_us - board.time_us > MAX_CATCH_UP_US:
            board.jump_to(now_us - MAX_CATCH_UP_US)

    def _apply_pending(self) -> None:
        """Apply the commands written so far, each at its own time (the lock held)."""
        pending = self._pending
        while pending:
            (seq, setpoint, flags, sample_seq), at_us = pending.popleft()
            if self._open:  # a command written as the device closed is dropped
                self._catch_up(at_us)
                self._board.command_at(seq, setpoint, flags, sample_seq, at_us)

    def read_sample(self) -> Sample | None:
        with self._lock:
            if not self._open:
                return None
            now_ns = self.clock.monotonic_ns()
            now_us = (now_ns - self._t0_ns) // 1000
            board = self._board
            pending = self._pending
            fields = None
            # The loop's case: one command since the last read, neither needing a catch-up.
            if len(pending) == 1 and now_us - board.time_us <= MAX_CATCH_UP_US:
                fields = board.command_read_at(pending[0], now_us)
                if fields is not None:
                    pending.popleft()
            if fields is None:
                self._apply_pending()
                self._catch_up(now_us)
                fields = board.read_at(now_us)
        seq, time_us, count, current, status, faults, last_command = fields
        # DeviceProfile.counts_to_angle written out, with its constants taken at open()
        sign, counts_per_turn, zero = self._angle
        angle = sign * (count / counts_per_turn) * 2.0 * _PI - zero
        # Sample(seq, device_time_us, encoder_count, joint_angle, current, status, faults,
        # last_command_seq, host_time, torque, phase, slip_events, theta), built as the tuple it
        # is (the NamedTuple's keyword-taking constructor costs a microsecond a read).
        return _new_tuple(
            Sample,
            (seq, time_us, count, angle, current, status, faults, last_command, now_ns / 1e9,
             None, None, 0, None),
        )  # fmt: skip

    def write_command(self, command: Command) -> None:
        """Queue the command at the device time now; the next read (or any use of the board)
        applies it there, before anything later."""
        seq, current_setpoint, enable, estop, clear_faults, _ = command
        flags = (
            (_ENABLE if enable else 0)
            | (_ESTOP if estop else 0)
            | (_CLEAR_FAULTS if clear_faults else 0)
        )
        if not self._open:
            return
        pending = self._pending
        now_us = (self.clock.monotonic_ns() - self._t0_ns) // 1000  # self._now_us(), inlined
        pending.append(((seq, current_setpoint, flags, 0), now_us))
        if len(pending) > _MAX_PENDING:  # written without reads: applied now, in order
            with self._lock:
                self._apply_pending()
