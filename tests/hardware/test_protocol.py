import math

import pytest
from cobs import cobs
from crc import Calculator, Crc16
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.hardware.protocol import (
    FRAME_VERSION,
    PROTOCOL_VERSION,
    CommandFlag,
    CommandMessage,
    FaultReport,
    FrameDecoder,
    Hello,
    HelloRequest,
    MessageType,
    ProtocolError,
    SampleMessage,
    encode,
    parse_payload,
)

MESSAGES = [
    HelloRequest(PROTOCOL_VERSION, 20),
    Hello("re35-dummy", (1, 2, 3), 2000, 86.0, 1.5, PROTOCOL_VERSION, 20),
    SampleMessage(7, 123_456_789, -4242, 0.25, 0x11, 0x01, 6),
    CommandMessage(9, -0.5, int(CommandFlag.ENABLE | CommandFlag.CLEAR_FAULTS), 7),
    FaultReport(99, 0x03, "no command for 20 ms"),
]
INDEPENDENT_CRC = Calculator(Crc16.XMODEM.value)


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips_through_one_frame(message: object) -> None:
    frame = encode(message)  # type: ignore[arg-type]
    assert frame.endswith(b"\x00") and frame.count(b"\x00") == 1
    decoded = list(FrameDecoder().feed(frame))
    assert len(decoded) == 1
    got = decoded[0]
    assert type(got) is type(message)
    for ours, theirs in zip(got, message, strict=True):  # type: ignore[call-overload]
        if isinstance(theirs, float):
            assert math.isclose(ours, theirs, rel_tol=1e-6)
        else:
            assert ours == theirs


def test_frame_layout_is_version_type_body_crc_big_endian() -> None:
    frame = encode(MESSAGES[2])
    payload = cobs.decode(frame[:-1])
    assert payload[0] == FRAME_VERSION
    assert payload[1] == MessageType.SAMPLE
    assert int.from_bytes(payload[-2:], "big") == INDEPENDENT_CRC.checksum(payload[:-2])


def test_byte_at_a_time_feeding_yields_the_same_messages() -> None:
    stream = b"".join(encode(m) for m in MESSAGES)  # type: ignore[arg-type]
    decoder = FrameDecoder()
    got = [m for byte in stream for m in decoder.feed(bytes([byte]))]
    assert [type(m) for m in got] == [type(m) for m in MESSAGES]


def test_corrupted_frame_is_counted_and_the_next_one_still_decodes() -> None:
    good = encode(MESSAGES[2])
    bad = bytearray(good)
    bad[5] ^= 0x10
    decoder = FrameDecoder()
    got = list(decoder.feed(good + bytes(bad) + good))
    assert got == [MESSAGES[2], MESSAGES[2]]
    assert decoder.stats.bad_frames == 1
    assert decoder.stats.frames == 2


def test_truncated_frame_is_dropped_at_the_next_delimiter() -> None:
    good = encode(MESSAGES[3])
    truncated = good[:6] + b"\x00"
    decoder = FrameDecoder()
    got = list(decoder.feed(good + truncated + good))
    assert len(got) == 2 and decoder.stats.bad_frames == 1


def test_joining_mid_frame_is_not_counted_as_an_error() -> None:
    good = encode(MESSAGES[2])
    decoder = FrameDecoder()
    got = list(decoder.feed(good[7:] + good))
    assert got == [MESSAGES[2]]
    assert decoder.stats.bad_frames == 0 and decoder.stats.startup_discards == 1


def test_endless_garbage_without_delimiter_is_bounded_and_counted() -> None:
    decoder = FrameDecoder()
    assert list(decoder.feed(b"\x55" * 10_000)) == []
    assert decoder.stats.oversize == 1
    assert list(decoder.feed(b"\x00" + encode(MESSAGES[0]))) == [MESSAGES[0]]


def test_parse_payload_names_what_is_wrong() -> None:
    payload = cobs.decode(encode(MESSAGES[0])[:-1])
    with pytest.raises(ProtocolError, match="CRC"):
        parse_payload(payload[:-1] + bytes([payload[-1] ^ 1]))
    wrong_version = bytes([FRAME_VERSION + 1]) + payload[1:-2]
    wrong_version += INDEPENDENT_CRC.checksum(wrong_version).to_bytes(2, "big")
    with pytest.raises(ProtocolError, match="protocol version byte"):
        parse_payload(wrong_version)
    unknown = bytes([FRAME_VERSION, 0x7F])
    unknown += INDEPENDENT_CRC.checksum(unknown).to_bytes(2, "big")
    with pytest.raises(ProtocolError, match="unknown message type"):
        parse_payload(unknown)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=300), max_size=8))
def test_fuzz_random_bytes_never_raise_and_never_yield_a_bad_crc(chunks: list[bytes]) -> None:
    decoder = FrameDecoder()
    for chunk in chunks:
        for _ in decoder.feed(chunk):
            payload = decoder.last_payload
            assert INDEPENDENT_CRC.checksum(payload[:-2]) == int.from_bytes(payload[-2:], "big")


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from(range(len(MESSAGES))), min_size=1, max_size=10),
    st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7)), max_size=6),
)
def test_fuzz_bit_flips_only_lose_frames_never_invent_them(
    order: list[int], flips: list[tuple[int, int]]
) -> None:
    stream = bytearray(b"".join(encode(MESSAGES[i]) for i in order))  # type: ignore[arg-type]
    for position, bit in flips:
        stream[position % len(stream)] ^= 1 << bit
    decoder = FrameDecoder()
    got = list(decoder.feed(bytes(stream)))
    assert all(message in MESSAGES for message in got)
    assert len(got) <= len(order)
    if not flips:
        assert len(got) == len(order)


def test_encoding_and_checking_frames_from_several_threads_gives_the_right_crcs() -> None:
    """The control loop encodes commands while the serial reader checks samples and the API
    thread encodes requests: each frame's CRC must not depend on the others (a shared
    ``crc.Calculator`` keeps its register between calls and mixed them up)."""
    import sys
    import threading

    messages = [CommandMessage(seq, 0.001 * seq, 1, seq) for seq in range(1, 3001)]
    expected = [encode(m) for m in messages]
    results: dict[int, list[bytes]] = {}

    def work(index: int) -> None:
        frames = [encode(m) for m in messages]
        decoder = FrameDecoder()
        for frame in frames:
            list(decoder.feed(frame))
        assert decoder.stats.crc_errors == 0
        results[index] = frames

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter allows
    try:
        threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(old)
    assert sorted(results) == [0, 1, 2]
    assert all(frames == expected for frames in results.values())


def test_every_message_type_has_exactly_one_codec() -> None:
    from backend.hardware.protocol import CODECS

    kinds = [codec.kind for codec in CODECS]
    assert sorted(kinds) == sorted(MessageType)
    assert len({codec.message_type for codec in CODECS}) == len(CODECS)


def test_encoding_something_that_is_not_a_message_names_its_type() -> None:
    with pytest.raises(TypeError, match="not a protocol message: tuple"):
        encode((1, 2))  # type: ignore[arg-type]
