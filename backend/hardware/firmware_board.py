"""The C firmware on a simulated board: the core of ``firmware/`` wired to a Python plant.

:class:`FirmwareBoard` is what the simulated device drives in-process and what the emulator
(:mod:`backend.hardware.firmware_pty`) serves on a pseudo-terminal. The firmware logic itself —
handshake, watchdog, e-stop and fault latches, current clamp, device-side rendering — is the
C core (:mod:`backend.hardware.firmware_core`); this module only moves device time forward in
ticks, steps the plant with the applied current at each tick, and hands the plant's encoder
count and measured current back to the core. Time is passed in (device µs), never read here.

A hung core is modelled as on the STM32: while :meth:`FirmwareBoard.advance_hung` runs, the plant
keeps moving with the last set-point until the independent watchdog's time passes, then the core
resets and the output comes up off, with ``RESET`` latched.
"""

from __future__ import annotations

import struct
from typing import Final, Protocol

from backend.hardware.fault_reports import FaultReportScanner
from backend.hardware.firmware_core import (
    DEFAULT_IWDG_US,
    DEFAULT_TICK_HZ,
    HostCore,
    HostStatus,
    make_config,
)
from backend.hardware.native_knee import NativeKnee, SimExchange
from backend.hardware.protocol import (
    CommandMessage,
    FaultReport,
    FrameDecoder,
    Hello,
    HelloRequest,
    SampleMessage,
    encode,
)

DEFAULT_WATCHDOG_MS: Final = 20
#: Ticks between drains of the core's UART buffer (16 KiB) in long catch-ups.
_COLLECT_TICKS: Final = 100
#: Bytes queued on the core's UART before an in-process read drains them (a run of at most
#: ``_COLLECT_TICKS`` ticks adds far less than the rest of the 16 KiB buffer).
_DRAIN_BYTES: Final = 4096


class Plant(Protocol):
    """What the board needs of the physics (``profiled_knee.ProfiledKnee`` fits)."""

    def step(self, current_command_a: float, dt: float) -> None: ...

    @property
    def encoder_count(self) -> int: ...

    @property
    def motor_current(self) -> float: ...


class FirmwareBoard:
    """One device: the C core, its plant and the e-stop input. Not thread-safe: one owner.

    Args:
        plant: the physics, stepped at every tick with the applied current [A].
        device_id: reported at the handshake.
        counts_per_rev: encoder counts per motor revolution (reported).
        gear_ratio: reported.
        current_limit: clamp for the set-point [A] (reported).
        watchdog_ms: default watchdog time [ms]; a handshake may set another.
        tick_hz: the core's tick (render) rate [Hz]; the plant is stepped at the same rate.
        iwdg_us: the modelled independent watchdog's time [µs].
        max_protocol: 2, or 1 to behave as version-1 firmware (no device-side rendering).
    """

    def __init__(
        self,
        plant: Plant,
        *,
        device_id: str,
        counts_per_rev: int,
        gear_ratio: float,
        current_limit: float,
        watchdog_ms: int = DEFAULT_WATCHDOG_MS,
        tick_hz: int = DEFAULT_TICK_HZ,
        iwdg_us: int = DEFAULT_IWDG_US,
        max_protocol: int = 2,
    ) -> None:
        self.plant = plant
        self.current_limit = current_limit
        self._exchange: SimExchange | None = None
        self.core = HostCore(
            make_config(
                device_id=device_id,
                counts_per_rev=counts_per_rev,
                gear_ratio=gear_ratio,
                current_limit=current_limit,
                watchdog_ms=watchdog_ms,
                tick_hz=tick_hz,
                max_protocol=max_protocol,
            ),
            iwdg_us=iwdg_us,
        )
        self.tick_us = self.core.tick_us
        self._tick_s = self.tick_us * 1e-6
        #: Device time [µs]: the core's clock plus any time skipped by :meth:`jump_to`.
        self.time_us = 0
        self._skipped_us = 0
        self.estop_input = False
        self._current = 0.0
        self.resets = 0
        self._reports = FaultReportScanner()
        self._outgoing = bytearray()
        self._sample_seq = 0

    @property
    def core(self) -> HostCore:
        """The C core (replaceable, e.g. by a core configured otherwise, before first use)."""
        return self._core

    @core.setter
    def core(self, core: HostCore) -> None:
        self._core = core
        plant = self.plant
        #: The one-argument calls of the in-process read and command, with the plant in C.
        self._exchange = (
            plant.exchange(core, core.tick_us, _COLLECT_TICKS)
            if isinstance(plant, NativeKnee)
            else None
        )

    # -- time -----------------------------------------------------------------------------------

    def advance(self, now_us: int) -> None:
        """Run ticks (plant, then core) from the last time up to ``now_us``."""
        if isinstance(self.plant, NativeKnee):
            return self._advance_native(self.plant, now_us)
        plant = self.plant
        step = self.core.step
        dt = self._tick_s
        current = self._current
        estop = self.estop_input
        ticks = 0
        while self.time_us + self.tick_us <= now_us:
            plant.step(current, dt)
            current = step(plant.encoder_count, plant.motor_current, estop)
            self.time_us += self.tick_us
            ticks += 1
            if ticks % _COLLECT_TICKS == 0:
                self._collect()  # keep the core's UART buffer from overflowing
        self._current = current
        if ticks:  # only a tick (or a poll, which collects itself) makes the core send
            self._collect()

    def _advance_native(self, plant: NativeKnee, now_us: int) -> None:
        """:meth:`advance` with the plant in C: up to ``_COLLECT_TICKS`` ticks per call."""
        ticks = (now_us - self.time_us) // self.tick_us
        current = self._current
        while ticks > 0:
            run = min(ticks, _COLLECT_TICKS)
            current = plant.run(self.core, run, current, self.estop_input)
            self.time_us += run * self.tick_us
            ticks -= run
            self._collect()  # keep the core's UART buffer from overflowing
        self._current = current

    def advance_hung(self, now_us: int, iwdg: bool = True) -> bool:
        """Device time passes up to ``now_us`` with the core hung: the plant keeps the last
        set-point until the independent watchdog resets the core. The reset ends the hang (the
        firmware boots again, output off, ``RESET`` latched) and the rest of the time runs
        normally. ``iwdg`` False models a board whose watchdog is not armed (a hang lasts).
        Returns True if the watchdog reset the core."""
        plant = self.plant
        dt = self._tick_s
        while self.time_us + self.tick_us <= now_us:
            plant.step(self._current, dt)
            self.time_us += self.tick_us
            if iwdg and self.core.elapse_hung(self.tick_us):
                self.resets += 1
                self._current = self.core.applied_current
                self._skipped_us = self.time_us  # the core's clock restarts at 0
                self.advance(now_us)
                return True
            self._skipped_us += self.tick_us
        self._collect()
        return False

    def jump_to(self, now_us: int) -> None:
        """Move the clock to ``now_us`` without running the physics (a catch-up cap for a host
        that could not keep up). The core's ticks still run, with the plant frozen, so its
        watchdog sees the time pass; beyond the longest watchdog (1 s) time is only skipped."""
        target = max(self.time_us, now_us - self.tick_us)
        ticks = (target - self.time_us) // self.tick_us
        run = min(ticks, 1_000_000 // self.tick_us)
        plant = self.plant
        count, measured = plant.encoder_count, plant.motor_current
        step = self.core.step
        current = self._current
        for tick in range(run):
            current = step(count, measured, self.estop_input)
            if tick % _COLLECT_TICKS == _COLLECT_TICKS - 1:
                self._collect()
        self._current = current
        self._skipped_us += (ticks - run) * self.tick_us
        self.time_us += ticks * self.tick_us
        self._collect()

    # -- bytes ----------------------------------------------------------------------------------

    def receive(self, data: bytes) -> None:
        """Bytes arriving on the UART (handled at the next tick's poll, or by :meth:`poll`)."""
        self.core.receive(data)

    def poll(self) -> None:
        """The main loop now: handle what was received (a new set-point applies at once)."""
        self.core.poll()
        self._current = self.core.applied_current
        self._collect()

    def transmit(self) -> bytes:
        """The bytes the core sent since the last call (samples, replies, fault reports)."""
        out = bytes(self._outgoing)
        self._outgoing.clear()
        return out

    def _collect(self) -> None:
        data = self.core.transmit()
        if not data:
            return
        self._outgoing += data
        if len(self._outgoing) > 1 << 20:  # nobody reads: keep the last frames only
            del self._outgoing[: len(self._outgoing) - (1 << 16)]
        self._reports.feed(data)

    # -- the in-process view (the simulated device) ---------------------------------------------

    def handle_hello_request(self, request: HelloRequest, now_us: int) -> Hello:
        """Start a session (output off); returns the core's HELLO."""
        self.advance(now_us)
        self.core.receive(encode(request))
        self.core.poll()
        data = self.core.transmit()
        hello = None
        for message in FrameDecoder().feed(b"\x00" + data):
            if isinstance(message, Hello):
                hello = message
            elif isinstance(message, FaultReport):
                self._reports.add(message)
        if hello is None:
            raise RuntimeError("the firmware core did not answer the handshake")
        return hello

    def handle_command(self, command: CommandMessage, now_us: int) -> None:
        """Apply one command now (the heartbeat)."""
        self.command_at(
            command.seq, command.current_setpoint, command.flags, command.sample_seq, now_us
        )

    def command_at(
        self, seq: int, current_setpoint: float, flags: int, sample_seq: int, now_us: int
    ) -> None:
        """:meth:`handle_command` with the fields: the ticks up to ``now_us``, then the COMMAND
        frame (encoded and polled in C; with the plant in C, both in one library call). What the
        core sends stays queued until a read drains it (:meth:`read_at`) or fault reports are
        taken; in-process samples are read with :meth:`read_at`: the sent stream is dropped."""
        ticks = (now_us - self.time_us) // self.tick_us
        exchange = self._exchange
        if exchange is not None and ticks <= _COLLECT_TICKS:
            command = (seq, current_setpoint, flags, sample_seq)
            if ticks < 0:
                ticks = 0
            try:
                current, pending = exchange.command(ticks, self._current, self.estop_input, command)
            except (OverflowError, struct.error):
                pass  # a set-point or number beyond the C field: converted as the C cast does
            else:
                self._current = current
                self.time_us += ticks * self.tick_us
                if pending > _DRAIN_BYTES:
                    self._collect()
                    self._outgoing.clear()
                return
        if ticks > 0:
            self.advance(now_us)
        self._current = self.core.command(seq, current_setpoint, flags, sample_seq)
        self._outgoing.clear()

    def sample_at(self, now_us: int) -> SampleMessage:
        """The ticks up to ``now_us``, then :meth:`sample` (:meth:`read_at`'s fields)."""
        if self._exchange is None:
            self.advance(now_us)
            return self.sample()
        return SampleMessage(*self.read_at(now_us))

    def read_at(self, now_us: int) -> tuple[int, int, int, float, int, int, int]:
        """The ticks up to ``now_us``, then the fields of :meth:`sample` as a plain tuple
        (``SampleMessage``'s order). With the plant in C one library call (the simulated
        device's read, 1000 times a second); a long catch-up is drained between runs."""
        exchange = self._exchange
        if exchange is None:
            self.advance(now_us)
            return tuple(self.sample())  # type: ignore[return-value]
        tick_us = self.tick_us
        ticks = (now_us - self.time_us) // tick_us
        if ticks > _COLLECT_TICKS:  # a long catch-up: drained between runs
            self._advance_native(self.plant, now_us - tick_us)  # type: ignore[arg-type]
            ticks = (now_us - self.time_us) // tick_us
        if ticks < 0:
            ticks = 0
        reading = exchange.read(ticks, self._current, self.estop_input)
        current, status, faults, count, last_command, pending, measured = reading
        self._current = current
        self.time_us = time_us = self.time_us + ticks * tick_us
        if pending > _DRAIN_BYTES:  # (in command_read_at too, the simulated device's read)
            self._collect()
            self._outgoing.clear()
        self._sample_seq = seq = (self._sample_seq + 1) & 0xFFFFFFFF
        return seq, time_us, count, measured, status, faults, last_command

    def command_read_at(
        self, command: tuple[tuple[int, float, int, int], int], now_us: int
    ) -> tuple[int, int, int, float, int, int, int] | None:
        """:meth:`command_at` of ``command`` ((seq, set-point [A], flags, sample_seq), its
        device time [µs]), then :meth:`read_at` at ``now_us``, in one library call (which
        counts the ticks and moves the clock); None (and nothing done) where the two calls
        are needed: the plant in Python, a long catch-up or a number beyond the C fields."""
        exchange = self._exchange
        if exchange is None:
            return None
        try:
            current, status, faults, count, last_command, pending, measured, time_us, seq, ok = (
                exchange.step(
                    self.time_us, self._sample_seq, self._current, self.estop_input, command, now_us
                )
            )
        except (OverflowError, struct.error):
            return None
        if not ok:
            return None
        self._current = current
        self.time_us = time_us
        self._sample_seq = seq
        if pending > _DRAIN_BYTES:
            self._collect()
            self._outgoing.clear()
        return seq, time_us, count, measured, status, faults, last_command

    def take_fault_reports(self) -> list[FaultReport]:
        """Fault reports the core sent since the last call."""
        self._collect()
        return self._reports.take()

    def status(self) -> HostStatus:
        """The core's state now."""
        return self.core.status()

    @property
    def applied_current(self) -> float:
        """The set-point at the amplifier now [A] (0 with the output off)."""
        return self.core.applied_current

    @property
    def faults(self) -> int:
        """Latched fault bits (``DeviceFault``)."""
        return int(self.core.status().faults)

    @property
    def enabled(self) -> bool:
        """The last command asked for the output and no fault is latched."""
        return bool(self.core.status().enabled)

    @property
    def watchdog_armed(self) -> bool:
        """Commands are arriving; the watchdog is counting."""
        return bool(self.core.status().watchdog_armed)

    @property
    def watchdog_ms(self) -> int:
        """The watchdog time in effect [ms]."""
        return int(self.core.status().watchdog_ms)

    @property
    def last_command_us(self) -> int:
        """Device time of the last valid command [µs]."""
        return int(self.core.status().last_command_us) + self._skipped_us

    @property
    def commands_received(self) -> int:
        return int(self.core.status().commands_received)

    def sample(self) -> SampleMessage:
        """The measurement now, as the core would report it; increments the sequence."""
        s = self.core.status()
        self._sample_seq = (self._sample_seq + 1) & 0xFFFFFFFF
        plant = self.plant
        return SampleMessage(
            self._sample_seq, self.time_us, int(plant.encoder_count), float(plant.motor_current),
            int(s.status), int(s.faults), int(s.last_command_seq),
        )  # fmt: skip
