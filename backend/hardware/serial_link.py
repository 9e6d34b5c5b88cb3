"""The byte link of a :class:`~backend.hardware.serial_device.SerialDevice`: a pyserial port
opened from a URL, frames written without ever blocking the control loop, and the reopen
after a transport error. What the bytes mean is the device's business, not the link's.

``serial.serial_for_url`` opens the transport, so ``/dev/ttyACM0``, ``/dev/pts/N``, ``loop://``
and ``socket://host:port`` all work.
"""

from __future__ import annotations

import contextlib
import os
import threading
from typing import Final

import serial

from backend.hardware.device import DeviceError
from backend.hardware.protocol import DELIMITER

#: How long one read waits for bytes [s] (the reader thread's poll of its stop flag).
READ_TIMEOUT_S: Final = 0.005
#: Pause between attempts to reopen a lost port [s].
REOPEN_INTERVAL_S: Final = 0.1


class SerialLink:
    """One pyserial port and its counters. Writes are serialised by a lock; one reader thread
    calls :meth:`read` and :meth:`reopen`.

    Args:
        url: a port name or pyserial URL (may be set later, before :meth:`open`).
        baudrate: for real UARTs; ignored by ptys, USB CDC and sockets.

    Attributes:
        write_overflows: frames dropped (or cut) because the link was backed up.
        read_errors: transport errors on read or write.
        reconnects: times the port was reopened after an error.
    """

    def __init__(self, url: str, baudrate: int) -> None:
        self.url = url
        self.baudrate = baudrate
        self.write_overflows = 0
        self.read_errors = 0
        self.reconnects = 0
        self._port: serial.SerialBase | None = None
        self._lock = threading.Lock()
        self._resync = False

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port (input flushed); raises :class:`DeviceError` naming the URL."""
        self._port = self._open_port()

    def _open_port(self) -> serial.SerialBase:
        try:
            port = serial.serial_for_url(
                self.url, baudrate=self.baudrate, timeout=READ_TIMEOUT_S, write_timeout=0.1
            )
        except (serial.SerialException, ValueError) as error:
            raise DeviceError(f"cannot open {self.url}: {error}") from None
        port.reset_input_buffer()
        return port

    def close(self) -> None:
        """Close the port. Idempotent."""
        if self._port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._port.close()
            self._port = None

    def write(self, frame: bytes) -> None:
        """Write one frame without ever blocking the caller.

        On a POSIX port the frame goes straight to the non-blocking descriptor: if the link is
        backed up (the device stopped reading) the frame is dropped and counted in
        ``write_overflows`` rather than stalling the control loop; the watchdog and the stale
        check handle the rest. After a partial write the next frame starts with an extra 0x00,
        so only the cut frame is lost. Other transports (``loop://``, ``socket://``) use
        pyserial's ``write``.
        """
        with self._lock:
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

    def read(self) -> bytes | None:
        """The bytes waiting (at least one, or b"" after the read timeout); None after a
        transport error (counted in ``read_errors``) or once the link is closed."""
        port = self._port
        if port is None:
            return None
        try:
            return bytes(port.read(max(1, port.in_waiting)))  # type: ignore[attr-defined]
        except (serial.SerialException, OSError, TypeError):
            self.read_errors += 1
            return None

    def reopen(self, stop: threading.Event) -> bool:
        """After a transport error: close, wait, reopen the same URL until ``stop`` is set.
        True once reopened (counted in ``reconnects``), False if stopped first."""
        with self._lock:
            if self._port is not None:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._port.close()
        while not stop.wait(REOPEN_INTERVAL_S):
            try:
                port = self._open_port()
            except DeviceError:
                continue
            with self._lock:
                self._port = port
            self.reconnects += 1
            return True
        return False
