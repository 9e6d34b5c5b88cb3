"""The component-model upload of protocol 2: RENDER_MODEL parts and their MODEL_REPLY.

A render model does not fit one 128-byte frame, so it travels as BEGIN, VALUES…, COMMIT
(docs/protocol.md, "Component models"); every part is answered by a MODEL_REPLY with its seq.
The messages' rows in the codec table are in :mod:`backend.hardware.protocol_messages`.
"""

from __future__ import annotations

import enum
import struct
from typing import Final, NamedTuple


class ModelOp(enum.IntEnum):
    """RENDER_MODEL.op: a model is uploaded as BEGIN, VALUES…, COMMIT."""

    BEGIN = 0  #: component = the number of components; values = (current bandwidth [Hz],)
    VALUES = 1  #: values[offset…] of component ``component``, of kind ``kind``
    COMMIT = 2  #: check the whole model; on success it is what start_render renders


#: Most values one RENDER_MODEL part carries (the 128-byte payload limit).
MODEL_MAX_VALUES: Final = 28


class RenderModelPart(NamedTuple):
    """Host → device (version 2): one part of a component-model upload (docs/protocol.md).

    ``kind`` is a component kind code (``firmware_components.KIND_CODES``), ``offset`` the
    index of ``values[0]`` in the component's value vector; ``values`` are float32.
    """

    seq: int
    op: int
    component: int
    kind: int
    offset: int
    values: tuple[float, ...] = ()


class ModelReply(NamedTuple):
    """Device → host: the answer to a RENDER_MODEL part. ``result`` is a :class:`ReplyResult`;
    a refusal names the ``component`` and the ``field`` (index into its values; 255 none) and
    the ``bound`` the device applied."""

    seq: int
    op: int
    result: int
    component: int
    field: int
    bound: float


MODEL_HEAD: Final = struct.Struct("<IBBBB")


def encode_render_model(message: RenderModelPart) -> bytes:
    """The RENDER_MODEL body: the head, then the values as float32."""
    if len(message.values) > MODEL_MAX_VALUES:
        raise ValueError(
            f"a RENDER_MODEL part carries at most {MODEL_MAX_VALUES} values, "
            f"got {len(message.values)}"
        )
    head = MODEL_HEAD.pack(
        message.seq & 0xFFFFFFFF, message.op, message.component, message.kind, message.offset
    )
    return head + struct.pack(f"<{len(message.values)}f", *message.values)


def decode_render_model(body: bytes) -> RenderModelPart:
    """The RENDER_MODEL body; ``ProtocolError`` for a wrong length (as every decoder)."""
    # Imported here: protocol_messages imports this module for its codec table.
    from backend.hardware.protocol_messages import ProtocolError

    extra = len(body) - MODEL_HEAD.size
    if extra < 0 or extra % 4 or extra // 4 > MODEL_MAX_VALUES:
        raise ProtocolError(
            f"RENDER_MODEL body must be {MODEL_HEAD.size} bytes and up to {MODEL_MAX_VALUES} "
            f"float32 values, got {len(body)} bytes"
        )
    seq, op, component, kind, offset = MODEL_HEAD.unpack(body[: MODEL_HEAD.size])
    values = struct.unpack(f"<{extra // 4}f", body[MODEL_HEAD.size :])
    return RenderModelPart(seq, op, component, kind, offset, tuple(values))
