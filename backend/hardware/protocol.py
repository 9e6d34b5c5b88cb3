"""The serial wire protocol: COBS framing, CRC-16, typed messages (see docs/protocol.md).

A frame on the wire is ``COBS(format ‖ type ‖ body ‖ crc16) ‖ 0x00``; the format byte is
always 1. The protocol version (2 here; version-1 firmware keeps working) is agreed in the
handshake: the host states the one it speaks, the device answers with the one it will use.
The CRC is CRC-16/XMODEM (the ``crc`` package) over ``format ‖ type ‖ body``, big-endian.
Bodies are little-endian ``struct`` layouts. :class:`FrameDecoder` accepts arbitrary byte
chunks, counts and drops corrupted or truncated frames, resynchronises at the next 0x00 and
never raises.
"""

from __future__ import annotations

import enum
import math
import struct
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Final, NamedTuple

from cobs import cobs
from crc import Calculator, Crc16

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


class MessageType(enum.IntEnum):
    """The first byte after the version."""

    HELLO_REQUEST = 0x01  #: host → device: start a session, set the watchdog
    HELLO = 0x02  #: device → host: handshake reply
    SAMPLE = 0x10  #: device → host, at the sample rate
    RENDER_SAMPLE = 0x11  #: device → host, at the sample rate, in a version-2 session
    COMMAND = 0x20  #: host → device, every control period (the heartbeat)
    FAULT = 0x30  #: device → host, when a fault latches
    RENDER_PARAMS = 0x40  #: host → device, between trials: the model and its limits (v2)
    REPLY = 0x41  #: device → host: accepted, or refused naming the field (v2)
    RENDER_CONTROL = 0x42  #: host → device: start or stop device-side rendering (v2)


class Capability(enum.IntFlag):
    """HELLO.capabilities bits (version 2)."""

    NONE = 0
    RENDER = 1 << 0  #: the device renders the model itself (RENDER_PARAMS, RENDER_CONTROL)
    IWDG = 1 << 1  #: an independent hardware watchdog resets a hung firmware


class ReplyResult(enum.IntEnum):
    """REPLY.result codes."""

    OK = 0
    OUT_OF_RANGE = 1  #: a field outside its accepted range
    PASSIVITY = 2  #: k_r above the Colgate–Schenkel bound 2·b/T at the device's period
    NOT_DELIVERABLE = 3  #: more torque than the device can deliver
    BUSY = 4  #: parameters sent while rendering
    NO_PARAMS = 5  #: start without accepted parameters
    FAULTED = 6  #: start with a fault or e-stop latched
    MALFORMED = 7  #: a body of the wrong length


class HelloRequest(NamedTuple):
    """Host → device. ``watchdog_ms`` 0 keeps the device default (20 ms)."""

    protocol_version: int
    watchdog_ms: int


class Hello(NamedTuple):
    """Device → host handshake reply. The last three fields exist from version 2 on:
    :class:`Capability` bits, the device's render (tick) rate and its sample rate [Hz]."""

    device_id: str
    firmware_version: tuple[int, int, int]
    counts_per_rev: int
    gear_ratio: float
    current_limit: float
    protocol_version: int
    watchdog_ms: int
    capabilities: int = 0
    render_rate_hz: int = 0
    sample_rate_hz: int = 1000


class SampleMessage(NamedTuple):
    """Device → host measurement. ``current`` in A, ``time_us`` device clock in µs."""

    seq: int
    time_us: int
    encoder_count: int
    current: float
    status: int
    faults: int
    last_command_seq: int


class RenderSampleMessage(NamedTuple):
    """Device → host in a version-2 session: a SAMPLE plus the device's rendering.

    φ [rad], φ̇ [rad/s], θ [rad], presented torque T [N·m] (0 when not rendering), phase
    (1 stick, 0 slip) and the slips rendered since rendering started.
    """

    seq: int
    time_us: int
    encoder_count: int
    current: float
    status: int
    faults: int
    last_command_seq: int
    phi: float
    phi_dot: float
    theta: float
    torque: float
    phase: int
    slip_events: int


#: RENDER_PARAMS fields after ``seq``, in wire order; REPLY.field indexes this tuple.
RENDER_PARAM_FIELDS: Final = (
    "inertia",
    "rotary_stiffness",
    "kinetic_torque",
    "max_static_torque",
    "gear_friction",
    "compensation_gain",
    "smoothing_velocity",
    "torque_per_amp",
    "torque_limit",
    "rad_per_count",
    "joint_zero",
    "joint_min",
    "joint_max",
    "velocity_limit",
    "damping",
    "velocity_cutoff_hz",
    "acceleration_cutoff_hz",
    "motor_sign",
    "render_watchdog_ms",
)


class RenderParams(NamedTuple):
    """Host → device between trials (version 2): what the device renders, and its limits.

    The model (J [kg·m²], k_r [N·m/rad], T_k, T_smax [N·m]); the actuator chain (gear friction
    [N·m], compensation gain, smoothing velocity [rad/s], joint torque per amp [N·m/A], joint
    torque limit [N·m]); the encoder (signed rad per raw count, joint zero [rad]); the safety
    limits (joint range [rad], velocity [rad/s]); the physical damping b [N·m·s/rad] the
    passivity check counts on; the estimator cut-offs [Hz]; the motor direction (±1) and the
    watchdog while rendering [ms] (0: the device default, 250 ms).
    """

    seq: int
    inertia: float
    rotary_stiffness: float
    kinetic_torque: float
    max_static_torque: float
    gear_friction: float
    compensation_gain: float
    smoothing_velocity: float
    torque_per_amp: float
    torque_limit: float
    rad_per_count: float
    joint_zero: float
    joint_min: float
    joint_max: float
    velocity_limit: float
    damping: float
    velocity_cutoff_hz: float
    acceleration_cutoff_hz: float
    motor_sign: int
    render_watchdog_ms: int


class Reply(NamedTuple):
    """Device → host answer to RENDER_PARAMS or RENDER_CONTROL (``request`` is its type).

    ``result`` is a :class:`ReplyResult`; a refusal names ``field`` (an index into
    :data:`RENDER_PARAM_FIELDS`, 255 for none) and the ``bound`` the device applied.
    """

    seq: int
    request: int
    result: int
    field: int
    bound: float


class RenderControl(NamedTuple):
    """Host → device: ``start`` 1 starts device-side rendering, 0 stops it (output off)."""

    seq: int
    start: int


class CommandMessage(NamedTuple):
    """Host → device. ``current_setpoint`` in A; ``flags`` are :class:`CommandFlag` bits."""

    seq: int
    current_setpoint: float
    flags: int
    sample_seq: int


class FaultReport(NamedTuple):
    """Device → host: the fault word after a new fault latched, and a short reason."""

    time_us: int
    faults: int
    reason: str


class CommandFlag(enum.IntFlag):
    NONE = 0
    ENABLE = 1 << 0
    ESTOP = 1 << 1
    CLEAR_FAULTS = 1 << 2

    @classmethod
    def of(cls, enable: bool, estop: bool, clear_faults: bool) -> CommandFlag:
        """The COMMAND flags for a host command's three switches."""
        flags = cls.NONE
        if enable:
            flags |= cls.ENABLE
        if estop:
            flags |= cls.ESTOP
        if clear_faults:
            flags |= cls.CLEAR_FAULTS
        return flags


Message = (
    HelloRequest
    | Hello
    | SampleMessage
    | RenderSampleMessage
    | CommandMessage
    | FaultReport
    | RenderParams
    | Reply
    | RenderControl
)

_HELLO_REQUEST = struct.Struct("<BH")
_HELLO = struct.Struct("<16s3BIffBH")
_HELLO_V2_TAIL = struct.Struct("<IHH")
_SAMPLE = struct.Struct("<IQifHHI")
_RENDER_SAMPLE = struct.Struct("<IQifHHIffffBI")
_RENDER_PARAMS = struct.Struct("<I17fbH")
_REPLY = struct.Struct("<IBBBf")
_RENDER_CONTROL = struct.Struct("<IB")
_COMMAND = struct.Struct("<IfBI")
_FAULT_HEAD = struct.Struct("<QH")
_MAX_REASON = 48


class ProtocolError(ValueError):
    """A payload that is not a valid message (bad CRC, version, type or length)."""


def _encode_body(message: Message) -> tuple[MessageType, bytes]:
    if isinstance(message, HelloRequest):
        return MessageType.HELLO_REQUEST, _HELLO_REQUEST.pack(
            message.protocol_version, message.watchdog_ms
        )
    if isinstance(message, Hello):
        ident = message.device_id.encode("ascii")
        if len(ident) > 16:
            raise ValueError(f"device_id must be ≤ 16 ASCII bytes, got {message.device_id!r}")
        body = _HELLO.pack(
            ident,
            *message.firmware_version,
            message.counts_per_rev,
            message.gear_ratio,
            message.current_limit,
            message.protocol_version,
            message.watchdog_ms,
        )
        if message.protocol_version >= 2:
            body += _HELLO_V2_TAIL.pack(
                message.capabilities, message.render_rate_hz, message.sample_rate_hz
            )
        return MessageType.HELLO, body
    if isinstance(message, RenderSampleMessage):
        return MessageType.RENDER_SAMPLE, _RENDER_SAMPLE.pack(
            message.seq & 0xFFFFFFFF, *message[1:]
        )
    if isinstance(message, RenderParams):
        return MessageType.RENDER_PARAMS, _RENDER_PARAMS.pack(*message)
    if isinstance(message, Reply):
        return MessageType.REPLY, _REPLY.pack(*message)
    if isinstance(message, RenderControl):
        return MessageType.RENDER_CONTROL, _RENDER_CONTROL.pack(*message)
    if isinstance(message, SampleMessage):
        return MessageType.SAMPLE, _SAMPLE.pack(
            message.seq & 0xFFFFFFFF,
            message.time_us,
            message.encoder_count,
            message.current,
            message.status,
            message.faults,
            message.last_command_seq & 0xFFFFFFFF,
        )
    if isinstance(message, CommandMessage):
        return MessageType.COMMAND, _COMMAND.pack(
            message.seq & 0xFFFFFFFF,
            message.current_setpoint,
            message.flags,
            message.sample_seq & 0xFFFFFFFF,
        )
    reason = message.reason.encode("ascii", "replace")[:_MAX_REASON]
    return MessageType.FAULT, _FAULT_HEAD.pack(message.time_us, message.faults) + reason


def encode(message: Message) -> bytes:
    """One complete frame for ``message``, delimiter included."""
    kind, body = _encode_body(message)
    payload = bytes((FRAME_VERSION, kind)) + body
    payload += crc16(bytes(payload)).to_bytes(2, "big")
    return bytes(cobs.encode(payload)) + DELIMITER


def _check(layout: struct.Struct, body: bytes, kind: MessageType) -> None:
    if len(body) != layout.size:
        raise ProtocolError(f"{kind.name} body must be {layout.size} bytes, got {len(body)}")


#: The messages whose body is one fixed layout, field for field (HELLO and FAULT are not).
_FIXED_LAYOUTS: Final[dict[MessageType, tuple[struct.Struct, Callable[..., Message]]]] = {
    MessageType.HELLO_REQUEST: (_HELLO_REQUEST, HelloRequest),
    MessageType.SAMPLE: (_SAMPLE, SampleMessage),
    MessageType.COMMAND: (_COMMAND, CommandMessage),
    MessageType.RENDER_SAMPLE: (_RENDER_SAMPLE, RenderSampleMessage),
    MessageType.RENDER_PARAMS: (_RENDER_PARAMS, RenderParams),
    MessageType.REPLY: (_REPLY, Reply),
    MessageType.RENDER_CONTROL: (_RENDER_CONTROL, RenderControl),
}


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
    body = payload[2:-2]
    fixed = _FIXED_LAYOUTS.get(kind)
    if fixed is not None:
        layout, message_type = fixed
        _check(layout, body, kind)
        return message_type(*layout.unpack(body))
    if kind is MessageType.HELLO:
        return _parse_hello(body)
    return _parse_fault(body)


def _parse_hello(body: bytes) -> Hello:
    if len(body) == _HELLO.size + _HELLO_V2_TAIL.size:
        tail = _HELLO_V2_TAIL.unpack(body[_HELLO.size :])
        body = body[: _HELLO.size]
    else:
        _check(_HELLO, body, MessageType.HELLO)
        tail = (0, 0, 1000)
    ident, major, minor, patch, cpr, gear, limit, version, watchdog = _HELLO.unpack(body)
    return Hello(
        ident.rstrip(b"\x00").decode("ascii", "replace"),
        (major, minor, patch),
        cpr,
        gear,
        limit,
        version,
        watchdog,
        *tail,
    )


def _parse_fault(body: bytes) -> FaultReport:
    if len(body) < _FAULT_HEAD.size or len(body) > _FAULT_HEAD.size + _MAX_REASON:
        raise ProtocolError(f"FAULT body of {len(body)} bytes is out of range")
    time_us, faults = _FAULT_HEAD.unpack(body[: _FAULT_HEAD.size])
    reason = body[_FAULT_HEAD.size :]
    # The reason is printable ASCII. This also refuses two frames merged by a corrupted
    # delimiter: CRC-16/XMODEM of a frame followed by its own CRC (and a 0x00) is 0, so such a
    # merge would pass the CRC of the frame behind it.
    if not all(0x20 <= byte < 0x7F for byte in reason):
        raise ProtocolError("FAULT reason is not printable ASCII")
    return FaultReport(time_us, faults, reason.decode("ascii"))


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
