"""The C firmware behind a pseudo-terminal: the firmware emulator.

It opens a pty (``os.openpty``) and serves the master side from one thread. The bytes go to
and from the C firmware core (``firmware/``, through :class:`~backend.hardware.firmware_board.
FirmwareBoard`), which runs at its own tick rate (10 kHz) in real time, with the simulated knee
as the plant: handshake, samples at 1 kHz, watchdog, e-stop and fault latching, device-side
rendering. The host side opens the slave path with
:class:`~backend.hardware.serial_device.SerialDevice`, exactly as it would open
``/dev/ttyACM0``.

Fault injection: drop or corrupt bytes at a rate (both directions), stall the firmware for N ms
(the core reads, sends and computes nothing, as if the MCU hung; the leg moves on, and the
modelled independent watchdog resets the core after 10 ms with the output off), or disconnect
for N ms (the link is dead both ways while the physics and the watchdog run on).
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import threading
import time
import tty
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.protocol import CommandMessage, FrameDecoder
from backend.hardware.realtime import make_current_thread_realtime

#: The emulated MCU's tick [µs]: the firmware's 10 kHz default render rate.
EMULATOR_TICK_US: Final = 100
#: Longest physics catch-up after the emulator thread itself was delayed [µs].
MAX_CATCH_UP_US: Final = 50_000
_LATENCY_SLOTS: Final = 4096


@dataclass
class FaultInjection:
    """What the emulator does wrong on purpose. Rates are per byte, 0…1."""

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_rate", "corrupt_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be between 0 and 1 (per byte), got {value!r}")


@dataclass
class EmulatorStats:
    """Counters of the emulator (plain ints; read from any thread)."""

    samples_sent: int = 0
    commands_received: int = 0
    bytes_dropped: int = 0
    bytes_corrupted: int = 0
    output_overflows: int = 0  #: frames not written because the host was not reading
    late_ticks: int = 0  #: sample ticks that started more than one period late
    latencies_us: list[int] = field(default_factory=list)  #: sample sent → command received


class FirmwareEmulator:
    """Serve a :class:`FirmwareBoard` (the C core and its plant) on a fresh pseudo-terminal.

    Args:
        core: the firmware on its simulated board.
        sample_rate_hz: how often the loop serves the link [Hz] (the core's own sample rate is
            1 kHz; its tick rate is the board's).
        injection: byte drop/corruption rates.
        realtime_priority: SCHED_FIFO priority for the serving thread, if the OS grants it.

    ``start()`` returns the slave path; ``stop()`` ends the thread and closes the pty.
    The injection methods may be called from any thread.
    """

    def __init__(
        self,
        core: FirmwareBoard,
        *,
        sample_rate_hz: float = 1000.0,
        injection: FaultInjection | None = None,
        realtime_priority: int | None = 70,
    ) -> None:
        if not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be > 0 Hz, got {sample_rate_hz!r}")
        self.core = core
        self.period_ns = round(1e9 / sample_rate_hz)
        self.injection = injection or FaultInjection()
        self.realtime_priority = realtime_priority
        self.realtime = False
        self.stats = EmulatorStats()
        self.decoder = FrameDecoder()
        self._rng = random.Random(self.injection.seed)
        self._master = -1
        self._slave = -1
        self.path = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._stall_until_ns = 0
        self._stall_watchdog = True
        self._resync = False
        self._disconnected_until_ns = 0
        self._t0_ns = 0
        self._sent_seq = np.zeros(_LATENCY_SLOTS, dtype=np.int64)
        self._sent_at_ns = np.zeros(_LATENCY_SLOTS, dtype=np.int64)
        self._last_seq = 0

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> str:
        """Open the pty, start serving; returns the path the host should open."""
        if self._thread is not None:
            raise RuntimeError("emulator already started")
        self._master, self._slave = os.openpty()
        # Raw mode on our side too: no echo, no CR/LF translation before the host configures it.
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self._stop.clear()
        self._t0_ns = time.monotonic_ns()
        self._thread = threading.Thread(target=self._serve, name="firmware-emulator", daemon=True)
        self._thread.start()
        return self.path

    def stop(self) -> None:
        """Stop serving and close the pty. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1

    def __enter__(self) -> FirmwareEmulator:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()

    # -- fault injection ----------------------------------------------------------------------

    def stall(self, duration_s: float, watchdog: bool = True) -> None:
        """Hang the firmware for ``duration_s``: nothing read, sent or computed by the core
        while the leg moves on with the last set-point. The modelled IWDG resets the core after
        its time (output off, RESET latched) and so ends the hang; ``watchdog`` False hangs a
        board without an armed IWDG for the whole time (a firmware that is not running)."""
        self._stall_watchdog = watchdog
        self._stall_until_ns = time.monotonic_ns() + round(duration_s * 1e9)

    def disconnect(self, duration_s: float) -> None:
        """Cut the link both ways for ``duration_s``; physics and watchdog keep running."""
        self._disconnected_until_ns = time.monotonic_ns() + round(duration_s * 1e9)

    def set_rates(self, drop_rate: float, corrupt_rate: float) -> None:
        """Change the byte drop and corruption rates (per byte, 0…1)."""
        self.injection = FaultInjection(drop_rate, corrupt_rate, self.injection.seed)

    def now_us(self) -> int:
        """The emulated device clock [µs] (0 at ``start``)."""
        return (time.monotonic_ns() - self._t0_ns) // 1000

    # -- the firmware loop --------------------------------------------------------------------

    def _serve(self) -> None:
        if self.realtime_priority is not None:
            # Firmware runs on its own MCU: give the emulator the CPU when it needs it.
            self.realtime = make_current_thread_realtime(self.realtime_priority)
        core = self.core
        period = self.period_ns
        next_tick = self._t0_ns + period
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if now < self._stall_until_ns:
                # The MCU is hung: nothing read or sent, but the leg moves and the IWDG counts.
                now_us = (now - self._t0_ns) // 1000
                if core.advance_hung(now_us, self._stall_watchdog):
                    self._stall_until_ns = now  # the watchdog reset ends the hang
                time.sleep(0.001)
                next_tick = time.monotonic_ns() + period
                continue
            # Wait for bytes until the next period is due; bytes are handed to the core on
            # arrival and handled at its next poll.
            wait = (next_tick - now) / 1e9
            if wait > 0:
                try:
                    ready, _, _ = select.select([self._master], [], [], wait)
                except (OSError, ValueError):
                    return
                if ready:
                    self._receive()
                    continue
            now = time.monotonic_ns()
            now_us = (now - self._t0_ns) // 1000
            if now_us - core.time_us > MAX_CATCH_UP_US:
                self.stats.late_ticks += 1
                core.jump_to(now_us - MAX_CATCH_UP_US)
            core.advance(now_us)
            out = core.transmit()
            if out:
                self._send(out)
            seq = int(core.status().sample_seq)
            if seq != self._last_seq:
                # The sequence restarts at 0 after a watchdog reset of the core.
                self.stats.samples_sent += seq - self._last_seq if seq > self._last_seq else seq
                self._last_seq = seq
                slot = seq % _LATENCY_SLOTS
                self._sent_seq[slot] = seq
                self._sent_at_ns[slot] = now
            next_tick += period
            if now - next_tick > period:
                self.stats.late_ticks += 1
                next_tick = now + period

    def _receive(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError:
            # No host has the slave open (EIO on some systems): nothing to read.
            time.sleep(0.001)
            return
        now = time.monotonic_ns()
        if now < self._disconnected_until_ns:
            return
        data = self._mangle(data)
        core = self.core
        now_us = (now - self._t0_ns) // 1000
        # Run the core up to now first, so the command is handled at its arrival time.
        if now_us - core.time_us > MAX_CATCH_UP_US:
            core.jump_to(now_us - MAX_CATCH_UP_US)
        core.advance(now_us)
        core.receive(data)
        core.poll()
        out = core.transmit()
        if out:
            self._send(out)
        for message in self.decoder.feed(data):
            if isinstance(message, CommandMessage):
                self.stats.commands_received += 1
                slot = message.sample_seq % _LATENCY_SLOTS
                if message.sample_seq and self._sent_seq[slot] == message.sample_seq:
                    self.stats.latencies_us.append(int(now - self._sent_at_ns[slot]) // 1000)
                    self._sent_seq[slot] = 0  # count each sample once
                    if len(self.stats.latencies_us) > 200_000:
                        del self.stats.latencies_us[:100_000]

    def _mangle(self, data: bytes) -> bytes:
        drop = self.injection.drop_rate
        corrupt = self.injection.corrupt_rate
        if drop == 0.0 and corrupt == 0.0:
            return data
        rng = self._rng
        out = bytearray()
        for byte in data:
            roll = rng.random()
            if roll < drop:
                self.stats.bytes_dropped += 1
                continue
            if roll < drop + corrupt:
                self.stats.bytes_corrupted += 1
                byte ^= 1 << rng.randrange(8)
            out.append(byte)
        return bytes(out)

    def _send(self, frame: bytes) -> None:
        if time.monotonic_ns() < self._disconnected_until_ns:
            return
        frame = self._mangle(frame)
        if self._resync:
            frame = b"\x00" + frame  # terminate the frame cut by the last partial write
        try:
            written = os.write(self._master, frame)
        except (BlockingIOError, OSError):
            written = 0
        if written < len(frame):
            self.stats.output_overflows += 1
            self._resync = self._resync or written > 0
        else:
            self._resync = False
