"""One file of byte-level frames (tests/data/wire_vectors.json), checked against both sides:
the Python protocol encodes and decodes every frame, and so does the C core's message layer.
A change on either side that breaks the other fails here."""

from __future__ import annotations

import ctypes
import json
from pathlib import Path
from typing import Any

import pytest
from cobs import cobs

from backend.hardware import protocol
from backend.hardware.firmware_core import decode_stream, library

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "wire_vectors.json").read_text("utf-8")
)["vectors"]
u8, u16, u32, u64, f32 = (
    ctypes.c_uint8,
    ctypes.c_uint16,
    ctypes.c_uint32,
    ctypes.c_uint64,
    ctypes.c_float,
)


class CHelloRequest(ctypes.Structure):
    _fields_ = [("protocol_version", u8), ("watchdog_ms", u16)]


class CHello(ctypes.Structure):
    _fields_ = [
        ("device_id", ctypes.c_char * 16),
        ("firmware", u8 * 3),
        ("counts_per_rev", u32),
        ("gear_ratio", f32),
        ("current_limit", f32),
        ("protocol_version", u8),
        ("watchdog_ms", u16),
        ("capabilities", u32),
        ("render_rate_hz", u16),
        ("sample_rate_hz", u16),
    ]


class CSample(ctypes.Structure):
    _fields_ = [
        ("seq", u32),
        ("time_us", u64),
        ("encoder_count", ctypes.c_int32),
        ("current", f32),
        ("status", u16),
        ("faults", u16),
        ("last_command_seq", u32),
        ("phi", f32),
        ("phi_dot", f32),
        ("theta", f32),
        ("torque", f32),
        ("phase", u8),
        ("slip_events", u32),
    ]


class CCommand(ctypes.Structure):
    _fields_ = [("seq", u32), ("current_setpoint", f32), ("flags", u8), ("sample_seq", u32)]


class CFault(ctypes.Structure):
    _fields_ = [("time_us", u64), ("faults", u16), ("reason", ctypes.c_char * 49)]


class CRenderParams(ctypes.Structure):
    _fields_ = [
        ("seq", u32),
        ("value", f32 * 17),
        ("motor_sign", ctypes.c_int8),
        ("render_watchdog_ms", u16),
    ]


class CReply(ctypes.Structure):
    _fields_ = [("seq", u32), ("request", u8), ("result", u8), ("field", u8), ("bound", f32)]


class CRenderControl(ctypes.Structure):
    _fields_ = [("seq", u32), ("start", u8)]


def c_struct(kind: str, fields: dict[str, Any]) -> tuple[ctypes.Structure, str]:
    """The C struct for a vector's fields and the name of the C encoder."""
    if kind == "HelloRequest":
        return CHelloRequest(**fields), "hello_request"
    if kind == "Hello":
        values = dict(fields)
        values["device_id"] = values["device_id"].encode("ascii")
        values["firmware"] = (u8 * 3)(*values.pop("firmware_version"))
        return CHello(**values), "hello"
    if kind in ("SampleMessage", "RenderSampleMessage"):
        return CSample(**fields), "sample"
    if kind == "CommandMessage":
        return CCommand(**fields), "command"
    if kind == "FaultReport":
        return CFault(fields["time_us"], fields["faults"], fields["reason"].encode()), "fault"
    if kind == "RenderParams":
        names = protocol.RENDER_PARAM_FIELDS[:17]
        values = (f32 * 17)(*(fields[name] for name in names))
        return (
            CRenderParams(
                fields["seq"], values, fields["motor_sign"], fields["render_watchdog_ms"]
            ),
            "render_params",
        )
    if kind == "Reply":
        return CReply(**fields), "reply"
    assert kind == "RenderControl"
    return CRenderControl(**fields), "render_control"


def python_message(kind: str, fields: dict[str, Any]) -> protocol.Message:
    values = dict(fields)
    if kind == "Hello":
        values["firmware_version"] = tuple(values["firmware_version"])
    return getattr(protocol, kind)(**values)  # type: ignore[no-any-return]


@pytest.mark.parametrize("vector", VECTORS, ids=[v["name"] for v in VECTORS])
def test_python_encodes_and_decodes_the_vector(vector: dict[str, Any]) -> None:
    frame = bytes.fromhex(vector["frame"])
    message = python_message(vector["type"], vector["fields"])
    assert protocol.encode(message) == frame
    decoded = list(protocol.FrameDecoder().feed(b"\x00" + frame))
    assert decoded == [message]


@pytest.mark.parametrize("vector", VECTORS, ids=[v["name"] for v in VECTORS])
def test_the_c_core_encodes_the_vector_byte_for_byte(
    firmware_build: Path, vector: dict[str, Any]
) -> None:
    lib = library()
    frame = bytes.fromhex(vector["frame"])
    struct, name = c_struct(vector["type"], vector["fields"])
    out = ctypes.create_string_buffer(256)
    encoder = getattr(lib, f"cr_wire_encode_{name}")
    if name == "sample":
        kind = 0x11 if vector["type"] == "RenderSampleMessage" else 0x10
        n = encoder(ctypes.byref(struct), ctypes.c_uint8(kind), out, ctypes.c_size_t(256))
    else:
        n = encoder(ctypes.byref(struct), out, ctypes.c_size_t(256))
    assert out.raw[:n] == frame


def test_the_c_decoder_yields_every_payload_of_the_transcript(firmware_build: Path) -> None:
    transcript = b"".join(bytes.fromhex(v["frame"]) for v in VECTORS)
    payloads, stats = decode_stream(transcript)
    expected = [bytes(cobs.decode(bytes.fromhex(v["frame"])[:-1])) for v in VECTORS]
    assert payloads == expected
    assert stats.bad_frames == 0


@pytest.mark.parametrize(
    ("kind", "name", "struct_type"),
    [
        ("HelloRequest", "hello_request", CHelloRequest),
        ("CommandMessage", "command", CCommand),
        ("RenderParams", "render_params", CRenderParams),
        ("RenderControl", "render_control", CRenderControl),
    ],
)
def test_the_c_core_parses_what_the_host_sends(
    firmware_build: Path, kind: str, name: str, struct_type: type[ctypes.Structure]
) -> None:
    lib = library()
    for vector in (v for v in VECTORS if v["type"] == kind):
        payload = bytes(cobs.decode(bytes.fromhex(vector["frame"])[:-1]))
        body = payload[2:-2]
        parsed = struct_type()
        assert getattr(lib, f"cr_wire_decode_{name}")(body, len(body), ctypes.byref(parsed)) == 1
        expected, _ = c_struct(kind, vector["fields"])
        assert bytes(parsed) == bytes(expected)
        # One byte short is refused.
        assert (
            getattr(lib, f"cr_wire_decode_{name}")(body[:-1], len(body) - 1, ctypes.byref(parsed))
            == 0
        )
