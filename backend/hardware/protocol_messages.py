"""The messages of the serial wire protocol and their body layouts (see docs/protocol.md).

Every message is a ``NamedTuple``; :data:`CODECS` is the one table of message types, each with
the body encoder and decoder it travels with. A fixed-layout message is one ``struct`` layout
field for field (:func:`fixed`); HELLO (a version-2 tail) and FAULT (a variable-length reason)
have their own functions. To add a message: a ``NamedTuple``, a :class:`MessageType` value and
one row of :data:`CODECS`. Framing, the CRC and the stream decoder are in
:mod:`backend.hardware.protocol`, which re-exports everything here.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Generic, NamedTuple, TypeVar

from backend.hardware.protocol_model import (
    ModelReply,
    RenderModelPart,
    decode_render_model,
    encode_render_model,
)


class ProtocolError(ValueError):
    """A payload that is not a valid message (bad CRC, version, type or length)."""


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
    RENDER_MODEL = 0x43  #: host → device, between trials: a component model, in parts (v2)
    MODEL_REPLY = 0x44  #: device → host: the answer to each RENDER_MODEL part (v2)


class Capability(enum.IntFlag):
    """HELLO.capabilities bits (version 2)."""

    NONE = 0
    RENDER = 1 << 0  #: the device renders the model itself (RENDER_PARAMS, RENDER_CONTROL)
    IWDG = 1 << 1  #: an independent hardware watchdog resets a hung firmware
    COMPONENTS = 1 << 2  #: the device renders component models (RENDER_MODEL)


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
    | RenderModelPart
    | ModelReply
)

M = TypeVar("M", bound=tuple[Any, ...])


@dataclass(frozen=True)
class Codec(Generic[M]):
    """One message type on the wire: its type byte, its tuple and its body encoder/decoder.

    ``decode`` raises :class:`ProtocolError` for a body that is not a valid ``message_type``.
    """

    kind: MessageType
    message_type: type[M]
    encode: Callable[[M], bytes]
    decode: Callable[[bytes], M]


def check_length(layout: struct.Struct, body: bytes, kind: MessageType) -> None:
    """:class:`ProtocolError` unless ``body`` has ``layout``'s size."""
    if len(body) != layout.size:
        raise ProtocolError(f"{kind.name} body must be {layout.size} bytes, got {len(body)}")


def fixed(
    kind: MessageType,
    layout: struct.Struct,
    message_type: type[M],
    wrap: tuple[str, ...] = (),
) -> Codec[M]:
    """The codec of a message whose body is ``layout``, field for field. The ``wrap`` fields
    are sequence numbers: sent modulo 2³² (host counters are not bounded)."""
    wrapped = tuple(message_type._fields.index(name) for name in wrap)  # type: ignore[attr-defined]

    def encode(message: M) -> bytes:
        values = list(message)
        for index in wrapped:
            values[index] &= 0xFFFFFFFF
        return layout.pack(*values)

    def decode(body: bytes) -> M:
        check_length(layout, body, kind)
        return message_type(*layout.unpack(body))

    return Codec(kind, message_type, encode, decode)


HELLO_LAYOUT: Final = struct.Struct("<16s3BIffBH")
HELLO_V2_TAIL: Final = struct.Struct("<IHH")
FAULT_HEAD: Final = struct.Struct("<QH")
MAX_REASON: Final = 48


def _encode_hello(message: Hello) -> bytes:
    ident = message.device_id.encode("ascii")
    if len(ident) > 16:
        raise ValueError(f"device_id must be ≤ 16 ASCII bytes, got {message.device_id!r}")
    body = HELLO_LAYOUT.pack(
        ident,
        *message.firmware_version,
        message.counts_per_rev,
        message.gear_ratio,
        message.current_limit,
        message.protocol_version,
        message.watchdog_ms,
    )
    if message.protocol_version >= 2:
        body += HELLO_V2_TAIL.pack(
            message.capabilities, message.render_rate_hz, message.sample_rate_hz
        )
    return body


def _decode_hello(body: bytes) -> Hello:
    if len(body) == HELLO_LAYOUT.size + HELLO_V2_TAIL.size:
        tail = HELLO_V2_TAIL.unpack(body[HELLO_LAYOUT.size :])
        body = body[: HELLO_LAYOUT.size]
    else:
        check_length(HELLO_LAYOUT, body, MessageType.HELLO)
        tail = (0, 0, 1000)
    ident, major, minor, patch, cpr, gear, limit, version, watchdog = HELLO_LAYOUT.unpack(body)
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


def _encode_fault(message: FaultReport) -> bytes:
    reason = message.reason.encode("ascii", "replace")[:MAX_REASON]
    return FAULT_HEAD.pack(message.time_us, message.faults) + reason


def _decode_fault(body: bytes) -> FaultReport:
    if len(body) < FAULT_HEAD.size or len(body) > FAULT_HEAD.size + MAX_REASON:
        raise ProtocolError(f"FAULT body of {len(body)} bytes is out of range")
    time_us, faults = FAULT_HEAD.unpack(body[: FAULT_HEAD.size])
    reason = body[FAULT_HEAD.size :]
    # The reason is printable ASCII. This also refuses two frames merged by a corrupted
    # delimiter: CRC-16/XMODEM of a frame followed by its own CRC (and a 0x00) is 0, so such a
    # merge would pass the CRC of the frame behind it.
    if not all(0x20 <= byte < 0x7F for byte in reason):
        raise ProtocolError("FAULT reason is not printable ASCII")
    return FaultReport(time_us, faults, reason.decode("ascii"))


#: Every message on the wire, one row each (docs/protocol.md, "Messages").
CODECS: Final[tuple[Codec[Any], ...]] = (
    fixed(MessageType.HELLO_REQUEST, struct.Struct("<BH"), HelloRequest),
    Codec(MessageType.HELLO, Hello, _encode_hello, _decode_hello),
    fixed(
        MessageType.SAMPLE,
        struct.Struct("<IQifHHI"),
        SampleMessage,
        wrap=("seq", "last_command_seq"),
    ),
    fixed(
        MessageType.RENDER_SAMPLE,
        struct.Struct("<IQifHHIffffBI"),
        RenderSampleMessage,
        wrap=("seq", "last_command_seq"),
    ),
    fixed(
        MessageType.COMMAND,
        struct.Struct("<IfBI"),
        CommandMessage,
        wrap=("seq", "sample_seq"),
    ),
    Codec(MessageType.FAULT, FaultReport, _encode_fault, _decode_fault),
    fixed(MessageType.RENDER_PARAMS, struct.Struct("<I17fbH"), RenderParams),
    fixed(MessageType.REPLY, struct.Struct("<IBBBf"), Reply),
    fixed(MessageType.RENDER_CONTROL, struct.Struct("<IB"), RenderControl),
    Codec(MessageType.RENDER_MODEL, RenderModelPart, encode_render_model, decode_render_model),
    fixed(MessageType.MODEL_REPLY, struct.Struct("<IBBBBf"), ModelReply),
)
#: :data:`CODECS` by type byte (decoding) and by message tuple (encoding).
CODEC_BY_KIND: Final[dict[MessageType, Codec[Any]]] = {codec.kind: codec for codec in CODECS}
CODEC_BY_TYPE: Final[dict[type, Codec[Any]]] = {codec.message_type: codec for codec in CODECS}
