"""The FAULT reports in what a board's core sent, kept while nobody reads the byte stream.

In-process (the simulated device) the core's UART stream of one SAMPLE a millisecond is never
read, but its FAULT reports must not be lost: :class:`FaultReportScanner` takes the sent bytes,
searches them in batches (:data:`SCAN_BYTES` at a time, and when the reports are taken) and keeps
the last 64 reports. The C decoder (``cr_wire_decode_stream_of``) checks every frame and hands
back only the FAULT payloads, so Python parses those, not the sample per millisecond (a Python
CRC each, once the simulated device's largest cost).
"""

from __future__ import annotations

import ctypes
from typing import Final

from backend.hardware.firmware_lib import library
from backend.hardware.protocol import (
    DELIMITER,
    FaultReport,
    MessageType,
    ProtocolError,
    parse_payload,
)

#: Bytes sent before they are searched for fault reports (about 2 s of samples).
SCAN_BYTES: Final = 1 << 16
#: Reports kept until taken.
KEPT_REPORTS: Final = 64


def payloads_of(data: bytes, message_type: int) -> list[bytes]:
    """The valid payloads (CRC included) of one message type in a byte stream, in order (the C
    decoder over every frame; :func:`~backend.hardware.firmware_core.decode_stream` keeps
    all types)."""
    max_frames = len(data) // 5 + 1
    out = ctypes.create_string_buffer(max(1, len(data)))
    lengths = (ctypes.c_uint32 * max_frames)()
    count = library().cr_wire_decode_stream_of(
        data, len(data), out, len(out), lengths, max_frames, None, message_type
    )
    raw = ctypes.string_at(out, sum(lengths[:count]))  # not .raw: a copy of the whole buffer
    payloads = []
    position = 0
    for length in lengths[:count]:
        payloads.append(raw[position : position + length])
        position += length
    return payloads


class FaultReportScanner:
    """The fault reports among the bytes a core sent (the last :data:`KEPT_REPORTS`)."""

    def __init__(self) -> None:
        self._unscanned = bytearray()  # sent, not yet searched for fault reports
        self._reports: list[FaultReport] = []

    def feed(self, data: bytes) -> None:
        """Bytes the core sent; searched once :data:`SCAN_BYTES` wait."""
        self._unscanned += data
        if len(self._unscanned) > SCAN_BYTES:
            self.scan()

    def add(self, report: FaultReport) -> None:
        """A report decoded elsewhere (the handshake's reply)."""
        self._reports.append(report)

    def scan(self) -> None:
        """Search the bytes fed so far, up to the last complete frame."""
        stream = self._unscanned
        end = stream.rfind(DELIMITER) + 1
        if end == 0:
            del stream[:-256]  # no frame ended: not the core's output; keep a frame's worth
            return
        payloads = payloads_of(bytes(stream[:end]), MessageType.FAULT)
        del stream[:end]  # what is left is a frame still being sent
        for payload in payloads:
            try:
                message = parse_payload(payload)
            except ProtocolError:
                continue  # as the stream decoder: a frame that does not parse is dropped
            if isinstance(message, FaultReport):
                self._reports.append(message)
        del self._reports[:-KEPT_REPORTS]

    def take(self) -> list[FaultReport]:
        """The reports found since the last call (scan first)."""
        self.scan()
        reports, self._reports = self._reports, []
        return reports
