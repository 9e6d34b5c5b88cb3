"""The serial wire protocol: COBS framing, CRC-16, typed messages (see docs/protocol.md).

A frame on the wire is ``COBS(format ‖ type ‖ body ‖ crc16) ‖ 0x00``; the format byte is
always 1. The protocol version (2 here; version-1 firmware keeps working) is agreed in the
handshake: the host states the one it speaks, the device answers with the one it will use.
The CRC is CRC-16/XMODEM (the ``crc`` package) over ``format ‖ type ‖ body``, big-endian.
Bodies are little-endian ``struct`` layouts. :class:`FrameDecoder` accepts arbitrary byte
chunks, counts and drops corrupted or truncated frames, resynchronises at the next 0x00 and
never raises. The messages and their body layouts are in
:mod:`backend.hardware.protocol_messages` (re-exported here).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final

from cobs import cobs
from crc import Calculator, Crc16

from backend.hardware.protocol_messages import (
    CODEC_BY_KIND,
    CODEC_BY_TYPE,
    CODECS,
    RENDER_PARAM_FIELDS,
    Capability,
    Codec,
    CommandFlag,
    CommandMessage,
    FaultReport,
    Hello,
    HelloRequest,
    Message,
    MessageType,
    ProtocolError,
    RenderControl,
    RenderParams,
    RenderSampleMessage,
    Reply,
    ReplyResult,
    SampleMessage,
)
from backend.hardware.protocol_model import ModelOp, ModelReply, RenderModelPart

__all__ = [
    "CODECS",
    "CODEC_BY_KIND",
    "CODEC_BY_TYPE",
    "DELIMITER",
    "FRAME_VERSION",
    "MAX_PAYLOAD",
    "PROTOCOL_VERSION",
    "RENDER_PARAM_FIELDS",
    "Capability",
    "Codec",
    "CommandFlag",
    "CommandMessage",
    "DecoderStats",
    "FaultReport",
    "FrameDecoder",
    "Hello",
    "HelloRequest",
    "Message",
    "MessageType",
    "ModelOp",
    "ModelReply",
    "ProtocolError",
    "RenderControl",
    "RenderModelPart",
    "RenderParams",
    "RenderSampleMessage",
    "Reply",
    "ReplyResult",
    "SampleMessage",
    "crc16",
    "encode",
    "finite_or_zero",
    "parse_payload",
]

#: The protocol version this host speaks (stated in HELLO_REQUEST; devices may answer 1).
PROTOCOL_VERSION: Final = 2
#: The first payload byte of every frame (the framing format, the same in versions 1 and 2).
FRAME_VERSION: Final = 1
DELIMITER: Final = b"\x00"
#: Longest decoded payload accepted; anything longer is a framing error.
MAX_PAYLOAD: Final = 128

#: One CRC calculator per thread: ``crc.Calculator`` keeps its register between calls, so a
#: shared one gives wrong checksums when the control loop encodes a command while the serial
#: reader checks a sample or another thread encodes a request (seen as CRC errors on a clean
#: link and as lost parameter uploads).
_CRC_PER_THREAD = threading.local()


def crc16(data: bytes) -> int:
    """CRC-16/XMODEM of ``data``. Thread-safe."""
    calculator: Calculator | None = getattr(_CRC_PER_THREAD, "calculator", None)
    if calculator is None:
        calculator = Calculator(Crc16.XMODEM.value, optimized=True)
        _CRC_PER_THREAD.calculator = calculator
    return int(calculator.checksum(data))


def encode(message: Message) -> bytes:
    """One complete frame for ``message``, delimiter included."""
    codec = CODEC_BY_TYPE.get(type(message))
    if codec is None:
        raise TypeError(f"not a protocol message: {type(message).__name__}")
    payload = bytes((FRAME_VERSION, codec.kind)) + codec.encode(message)
    payload += crc16(payload).to_bytes(2, "big")
    return bytes(cobs.encode(payload)) + DELIMITER


def parse_payload(payload: bytes) -> Message:
    """Decode one COBS-decoded payload; :class:`ProtocolError` if it is not a valid message."""
    if len(payload) < 4:
        raise ProtocolError(f"payload of {len(payload)} bytes is shorter than the 4-byte minimum")
    if crc16(bytes(payload[:-2])) != int.from_bytes(payload[-2:], "big"):
        raise ProtocolError("CRC-16 mismatch")
    if payload[0] != FRAME_VERSION:
        raise ProtocolError(
            f"frame format (protocol version byte) {payload[0]}, expected {FRAME_VERSION}"
        )
    try:
        kind = MessageType(payload[1])
    except ValueError:
        raise ProtocolError(f"unknown message type 0x{payload[1]:02x}") from None
    codec = CODEC_BY_KIND.get(kind)
    if codec is None:
        raise ProtocolError(f"message type {kind.name} has no codec")
    message: Message = codec.decode(payload[2:-2])
    return message


@dataclass
class DecoderStats:
    """Counters of a :class:`FrameDecoder` (plain ints; read them from any thread)."""

    frames: int = 0  #: valid messages yielded
    bad_frames: int = 0  #: frames dropped (COBS, CRC, version, type or length error)
    crc_errors: int = 0  #: of which CRC mismatches
    oversize: int = 0  #: of which longer than the maximum frame length
    bytes_in: int = 0
    #: a bad first frame after start: the tail of a frame cut when the port was opened
    startup_discards: int = 0


class FrameDecoder:
    """Splits a byte stream at 0x00 delimiters and parses each frame.

    Feed it arbitrary chunks; it keeps a partial frame between calls. A bad frame is counted and
    dropped and decoding resumes at the next delimiter: it never raises. Not thread-safe: one
    reader owns it.
    """

    def __init__(self) -> None:
        self.stats = DecoderStats()
        #: The COBS-decoded payload of the message yielded last (CRC included), for checks.
        self.last_payload = b""
        self._buffer = bytearray()
        self._discarding = False
        self._first = True

    def feed(self, data: bytes) -> Iterator[Message]:
        """Yield every complete valid message found in ``data`` (plus buffered bytes)."""
        self.stats.bytes_in += len(data)
        start = 0
        while True:
            end = data.find(DELIMITER, start)
            if end < 0:
                self._append(data[start:])
                return
            self._append(data[start:end])
            frame = bytes(self._buffer)
            discarded = self._discarding
            self._buffer.clear()
            self._discarding = False
            start = end + 1
            if discarded:
                continue
            if not frame:
                continue  # back-to-back delimiters: an idle line, not an error
            message = self._parse(frame)
            if message is not None:
                self.stats.frames += 1
                yield message

    def _append(self, chunk: bytes) -> None:
        if self._discarding or not chunk:
            return
        if len(self._buffer) + len(chunk) > MAX_PAYLOAD + MAX_PAYLOAD // 254 + 2:
            self._buffer.clear()
            self._discarding = True
            self.stats.bad_frames += 1
            self.stats.oversize += 1
            return
        self._buffer += chunk

    def _parse(self, frame: bytes) -> Message | None:
        first, self._first = self._first, False
        try:
            payload = cobs.decode(frame)
            message = parse_payload(payload)
        except (cobs.DecodeError, ProtocolError) as error:
            if first:
                # Joining a stream mid-frame: the first "frame" is the tail of one. Not an error.
                self.stats.startup_discards += 1
                return None
            self.stats.bad_frames += 1
            if "CRC" in str(error):
                self.stats.crc_errors += 1
            return None
        self.last_payload = bytes(payload)
        return message


def finite_or_zero(value: float) -> float:
    """A non-finite float replaced by 0.0 (for building commands defensively)."""
    return value if math.isfinite(value) else 0.0
