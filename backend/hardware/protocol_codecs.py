"""The body layouts of the wire protocol's messages: :data:`CODECS`, one row per message type.

A fixed-layout message is one ``struct`` layout field for field (:func:`fixed`); HELLO (a
version-2 tail), FAULT (a variable-length reason) and RENDER_MODEL (a variable number of
values) have their own functions. The messages are in :mod:`backend.hardware.protocol_messages`.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Generic, TypeVar

from backend.hardware.protocol_messages import (
    MODEL_MAX_VALUES,
    CommandMessage,
    FaultReport,
    Hello,
    HelloRequest,
    MessageType,
    ModelReply,
    ProtocolError,
    RenderControl,
    RenderModelPart,
    RenderParams,
    RenderSampleMessage,
    Reply,
    SampleMessage,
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


_MODEL_HEAD: Final = struct.Struct("<IBBBB")


def _encode_render_model(message: RenderModelPart) -> bytes:
    if len(message.values) > MODEL_MAX_VALUES:
        raise ValueError(
            f"a RENDER_MODEL part carries at most {MODEL_MAX_VALUES} values, "
            f"got {len(message.values)}"
        )
    head = _MODEL_HEAD.pack(
        message.seq & 0xFFFFFFFF, message.op, message.component, message.kind, message.offset
    )
    return head + struct.pack(f"<{len(message.values)}f", *message.values)


def _decode_render_model(body: bytes) -> RenderModelPart:
    extra = len(body) - _MODEL_HEAD.size
    if extra < 0 or extra % 4 or extra // 4 > MODEL_MAX_VALUES:
        raise ProtocolError(
            f"RENDER_MODEL body must be {_MODEL_HEAD.size} bytes and up to {MODEL_MAX_VALUES} "
            f"float32 values, got {len(body)} bytes"
        )
    seq, op, component, kind, offset = _MODEL_HEAD.unpack(body[: _MODEL_HEAD.size])
    values = struct.unpack(f"<{extra // 4}f", body[_MODEL_HEAD.size :])
    return RenderModelPart(seq, op, component, kind, offset, tuple(values))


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
    Codec(MessageType.RENDER_MODEL, RenderModelPart, _encode_render_model, _decode_render_model),
    fixed(MessageType.MODEL_REPLY, struct.Struct("<IBBBBf"), ModelReply),
)
#: :data:`CODECS` by type byte (decoding) and by message tuple (encoding).
CODEC_BY_KIND: Final[dict[MessageType, Codec[Any]]] = {codec.kind: codec for codec in CODECS}
CODEC_BY_TYPE: Final[dict[type, Codec[Any]]] = {codec.message_type: codec for codec in CODECS}
