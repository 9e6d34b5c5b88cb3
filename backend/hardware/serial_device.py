"""The serial link to the dummy's MCU (or to the firmware emulator), over pyserial.

``serial.serial_for_url`` opens the transport, so ``/dev/ttyACM0``, ``/dev/pts/N``, ``loop://``
and ``socket://host:port`` all work. A reader thread owns the byte stream and the
:class:`~backend.hardware.protocol.FrameDecoder` (byte reading apart from frame parsing); it
publishes the latest sample by a single reference assignment, so the control thread reads it
without a lock. Writes go under a lock.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from typing import Final

import serial

from backend.hardware.device import Command, DeviceError, DeviceInfo, LinkCounters, Sample
from backend.hardware.profile import DeviceProfile, check_handshake
from backend.hardware.protocol import (
    DELIMITER,
    PROTOCOL_VERSION,
    CommandFlag,
    CommandMessage,
    DecoderStats,
    FaultReport,
    FrameDecoder,
    Hello,
    HelloRequest,
    SampleMessage,
    encode,
    finite_or_zero,
)

HANDSHAKE_TIMEOUT_S: Final = 0.25
HANDSHAKE_ATTEMPTS: Final = 4
_READ_TIMEOUT_S: Final = 0.005
_REOPEN_INTERVAL_S: Final = 0.1


class SerialDevice:
    """A :class:`~backend.hardware.device.Device` over a pyserial URL.

    Args:
        url: a port name or pyserial URL.
        profile: converts encoder counts to the joint angle and is checked against the
            handshake (a mismatch raises :class:`~backend.hardware.profile.ProfileError`).
        kind: reported as ``Device.kind`` (``"serial"``; ``"emulator"`` for the demo path).
        watchdog_ms: watchdog time to request at the handshake (0: the device default).
        baudrate: for real UARTs; ignored by ptys, USB CDC and sockets.

    ``read_sample`` and ``write_command`` are safe from one control thread while the reader
    thread runs; ``open``/``close`` from the owner.
    """

    def __init__(
        self,
        url: str,
        profile: DeviceProfile,
        *,
        kind: str = "serial",
        watchdog_ms: int = 0,
        baudrate: int = 1_000_000,
    ) -> None:
        self.url = url
        self.profile = profile
        self._kind = kind
        self.watchdog_ms = watchdog_ms if watchdog_ms > 0 else profile.watchdog_ms
        self.baudrate = baudrate
        self.decoder = FrameDecoder()
        self.info: DeviceInfo | None = None
        self.fault_reports: deque[FaultReport] = deque(maxlen=64)
        self.samples_received = 0
        self.read_errors = 0
        self.reconnects = 0
        #: Frames dropped (or cut) because the link was backed up.
        self.write_overflows = 0
        self._resync = False
        self._port: serial.SerialBase | None = None
        self._write_lock = threading.Lock()
        self._latest: Sample | None = None
        self._hello: Hello | None = None
        self._hello_event = threading.Event()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    @property
    def kind(self) -> str:
        return self._kind

    @property
    def streams_samples(self) -> bool:
        """Samples arrive on the device's own clock (the controller may phase-lock to them)."""
        return True

    def link_counters(self) -> LinkCounters:
        """The reader's cumulative bad-frame and CRC-error counts."""
        stats = self.decoder.stats
        return LinkCounters(bad_frames=stats.bad_frames, crc_errors=stats.crc_errors)

    # Device-side rendering (backend/hardware/device.py): not offered by protocol v1.
    @property
    def renders_on_device(self) -> bool:
        return False

    def upload_render_params(self, params: object) -> None:
        raise DeviceError(f"{self.url}: this firmware does not render on the device")

    def start_render(self) -> None:
        raise DeviceError(f"{self.url}: this firmware does not render on the device")

    def stop_render(self) -> None:
        """Nothing renders on the device; the host's commands are the output."""

    @property
    def stats(self) -> DecoderStats:
        """Frame counters of the reader (valid, bad, CRC errors)."""
        return self.decoder.stats

    # -- lifecycle ----------------------------------------------------------------------------

    def open(self) -> DeviceInfo:
        """Open the port, start the reader and handshake; raises :class:`DeviceError`."""
        if self._reader is not None:
            raise DeviceError(f"{self.url}: already open")
        self._port = self._open_port()
        self._stop.clear()
        self._reader = threading.Thread(
            target=self._read_loop, name=f"serial-reader {self.url}", daemon=True
        )
        self._reader.start()
        try:
            info = self.handshake()
            check_handshake(self.profile, info)
        except BaseException:
            self.close()
            raise
        return info

    def _open_port(self) -> serial.SerialBase:
        try:
            port = serial.serial_for_url(
                self.url, baudrate=self.baudrate, timeout=_READ_TIMEOUT_S, write_timeout=0.1
            )
        except (serial.SerialException, ValueError) as error:
            raise DeviceError(f"cannot open {self.url}: {error}") from None
        port.reset_input_buffer()
        return port

    def handshake(self) -> DeviceInfo:
        """Send a hello request and wait for the reply; the device output is off afterwards."""
        self._hello_event.clear()
        request = encode(HelloRequest(PROTOCOL_VERSION, self.watchdog_ms))
        for _ in range(HANDSHAKE_ATTEMPTS):
            self._write(request)
            if self._hello_event.wait(HANDSHAKE_TIMEOUT_S):
                break
        else:
            raise DeviceError(
                f"{self.url}: no handshake reply after {HANDSHAKE_ATTEMPTS} attempts "
                f"({HANDSHAKE_TIMEOUT_S * 1000:.0f} ms each); is the firmware running?"
            )
        hello = self._hello
        assert hello is not None
        if hello.protocol_version != PROTOCOL_VERSION:
            raise DeviceError(
                f"{self.url}: device speaks protocol {hello.protocol_version}, "
                f"host {PROTOCOL_VERSION}"
            )
        self.info = DeviceInfo(
            device_id=hello.device_id,
            firmware_version=".".join(str(part) for part in hello.firmware_version),
            counts_per_rev=hello.counts_per_rev,
            gear_ratio=hello.gear_ratio,
            current_limit=hello.current_limit,
            protocol_version=hello.protocol_version,
            watchdog_ms=hello.watchdog_ms,
        )
        return self.info

    def close(self) -> None:
        """Send a zero, disabled command, stop the reader and close the port. Idempotent."""
        if self._port is not None:
            with contextlib.suppress(DeviceError):
                self.write_command(Command(0, 0.0, enable=False, estop=False))
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
            self._reader = None
        if self._port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._port.close()
            self._port = None
        self._latest = None

    # -- data path ----------------------------------------------------------------------------

    def read_sample(self) -> Sample | None:
        return self._latest

    def write_command(self, command: Command) -> None:
        flags = CommandFlag.of(command.enable, command.estop, command.clear_faults)
        # A disabled command carries zero current, and a NaN setpoint never leaves the host
        # enabled (it would latch COMMAND_INVALID on the device anyway).
        setpoint = finite_or_zero(command.current_setpoint) if command.enable else 0.0
        if setpoint == 0.0 and command.current_setpoint != 0.0:
            flags &= ~CommandFlag.ENABLE
        self._write(encode(CommandMessage(command.seq, setpoint, int(flags), command.sample_seq)))

    def _write(self, frame: bytes) -> None:
        """Write one frame without ever blocking the caller.

        On a POSIX port the frame goes straight to the non-blocking descriptor: if the link is
        backed up (the device stopped reading) the frame is dropped and counted in
        ``write_overflows`` rather than stalling the control loop; the watchdog and the stale
        check handle the rest. After a partial write the next frame starts with an extra 0x00,
        so only the cut frame is lost. Other transports (``loop://``, ``socket://``) use
        pyserial's ``write``.
        """
        with self._write_lock:
            port = self._port
            if port is None:
                raise DeviceError(f"{self.url}: not open")
            fd = getattr(port, "fd", None)
            try:
                if isinstance(fd, int) and fd >= 0:
                    data = DELIMITER + frame if self._resync else frame
                    try:
                        written = os.write(fd, data)
                    except BlockingIOError:
                        written = 0
                    if written < len(data):
                        self.write_overflows += 1
                        self._resync = self._resync or written > 0
                    else:
                        self._resync = False
                else:
                    port.write(frame)
            except (serial.SerialException, OSError) as error:
                self.read_errors += 1
                raise DeviceError(f"{self.url}: write failed: {error}") from None

    def _read_loop(self) -> None:
        decoder = self.decoder
        profile = self.profile
        while not self._stop.is_set():
            port = self._port
            if port is None:
                return
            try:
                data = port.read(max(1, port.in_waiting))  # type: ignore[attr-defined]
            except (serial.SerialException, OSError, TypeError):
                self.read_errors += 1
                if not self._reopen():
                    return
                continue
            if not data:
                continue
            now = time.monotonic()
            for message in decoder.feed(data):
                if isinstance(message, SampleMessage):
                    self.samples_received += 1
                    self._latest = Sample(
                        seq=message.seq,
                        device_time_us=message.time_us,
                        encoder_count=message.encoder_count,
                        joint_angle=profile.counts_to_angle(message.encoder_count),
                        current=message.current,
                        status=message.status,
                        faults=message.faults,
                        last_command_seq=message.last_command_seq,
                        host_time=now,
                    )
                elif isinstance(message, Hello):
                    self._hello = message
                    self._hello_event.set()
                elif isinstance(message, FaultReport):
                    self.fault_reports.append(message)

    def _reopen(self) -> bool:
        """After a transport error: close, wait, reopen the same URL until stopped."""
        self._latest = None
        with self._write_lock:
            if self._port is not None:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._port.close()
        while not self._stop.wait(_REOPEN_INTERVAL_S):
            try:
                port = self._open_port()
            except DeviceError:
                continue
            with self._write_lock:
                self._port = port
            self.reconnects += 1
            return True
        return False
