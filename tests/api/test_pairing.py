from __future__ import annotations

import pytest

from backend.api.pairing import (
    ALPHABET,
    CODE_LENGTH,
    PairingBook,
    PairingRejected,
    RateLimited,
    SlidingWindowLimiter,
    normalise_code,
)


def test_codes_are_short_unambiguous_and_single_use() -> None:
    book = PairingBook(ttl_s=60.0, attempts_per_minute=10)
    code = book.issue("s1", now=0.0)
    assert len(code.code) == CODE_LENGTH
    assert set(code.code) <= set(ALPHABET)
    assert not set("01IOL") & set(code.code)
    assert book.redeem(code.code.lower(), "tablet", now=1.0).session_id == "s1"
    with pytest.raises(PairingRejected, match="already used or expired"):
        book.redeem(code.code, "tablet", now=2.0)


def test_codes_expire() -> None:
    book = PairingBook(ttl_s=60.0, attempts_per_minute=10)
    code = book.issue("s1", now=0.0)
    with pytest.raises(PairingRejected):
        book.redeem(code.code, "tablet", now=60.0)


def test_a_new_code_replaces_the_sessions_old_one() -> None:
    book = PairingBook(ttl_s=60.0, attempts_per_minute=10)
    old = book.issue("s1", now=0.0)
    other = book.issue("s2", now=0.0)
    new = book.issue("s1", now=1.0)
    with pytest.raises(PairingRejected):
        book.redeem(old.code, "tablet", now=2.0)
    assert book.redeem(new.code, "tablet", now=2.0).session_id == "s1"
    assert book.redeem(other.code, "tablet", now=2.0).session_id == "s2"


def test_attempts_are_rate_limited_per_client() -> None:
    book = PairingBook(ttl_s=600.0, attempts_per_minute=3)
    code = book.issue("s1", now=0.0)
    for _ in range(3):
        with pytest.raises(PairingRejected):
            book.redeem("ZZZZZZ", "attacker", now=1.0)
    with pytest.raises(RateLimited) as caught:
        book.redeem(code.code, "attacker", now=2.0)
    assert 0 < caught.value.retry_after_s <= 60
    # Another client is not blocked, and the limit lifts after the window.
    assert book.redeem(code.code, "tablet", now=2.0).session_id == "s1"
    with pytest.raises(PairingRejected):
        book.redeem("ZZZZZZ", "attacker", now=62.0)


def test_sliding_window_counts_only_recent_events() -> None:
    limiter = SlidingWindowLimiter(limit=2, window_s=10.0)
    limiter.hit("k", 0.0)
    limiter.hit("k", 5.0)
    with pytest.raises(RateLimited):
        limiter.hit("k", 9.0)
    limiter.hit("k", 10.5)


def test_normalise_code_drops_spaces_and_dashes() -> None:
    assert normalise_code(" ab3-x7 q ") == "AB3X7Q"


def test_a_flood_from_many_other_peers_never_locks_out_the_tablet() -> None:
    # The old global cap (6 × the per-client limit) fell to 60 peers × 1 wrong code.
    book = PairingBook(ttl_s=600.0, attempts_per_minute=3)
    code = book.issue("s1", now=0.0)
    for peer in range(200):
        for _ in range(3):
            with pytest.raises(PairingRejected):
                book.redeem("WRONG2", f"10.0.{peer // 250}.{peer % 250}", now=1.0)
    assert book.redeem(code.code, "192.168.1.20", now=2.0).session_id == "s1"


def test_ipv6_peers_are_keyed_by_their_64_block_and_ipv4_mapped_as_ipv4() -> None:
    from backend.api.pairing import client_key

    assert client_key("2001:db8:1:2::5") == client_key("2001:db8:1:2:ffff::9")
    assert client_key("2001:db8:1:2::5") != client_key("2001:db8:1:3::5")
    assert client_key("::ffff:192.0.2.7") == "192.0.2.7"
    assert client_key(None) == "unknown"
