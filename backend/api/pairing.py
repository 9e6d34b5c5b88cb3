"""Pairing a participant tablet with one session by a short code (or its QR code).

A code is single-use, scoped to one session and expires after ``ttl_s``. Attempts are rate
limited per client (:func:`client_key`: the peer address uvicorn saw, an IPv6 client by its
/64), never overall: a global cap would let one client flooding wrong codes lock every tablet
out. Walking the code space (31⁶ ≈ 8.9·10⁸) stays hopeless: even 250 addresses at 10 attempts a
minute try 25 000 codes in a code's 10 minutes, a chance of 3·10⁻⁵. Thread-safe.
"""

from __future__ import annotations

import ipaddress
import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass

#: No 0/O, 1/I/L: codes are read off a screen and typed on a tablet.
ALPHABET = "ABCDEFGHJKMNPQRSTUVWXYZ23456789"
CODE_LENGTH = 6


@dataclass(frozen=True, slots=True)
class PairingCode:
    code: str
    session_id: str
    expires_at: float  # time.time() seconds


class PairingRejected(Exception):
    """The code is unknown, used or expired (401)."""


class RateLimited(Exception):
    """Too many attempts (429); ``retry_after_s`` says when to try again."""

    def __init__(self, message: str, retry_after_s: float) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


def normalise_code(text: str) -> str:
    """Upper-case, without spaces or dashes, as people type codes."""
    return "".join(ch for ch in text.upper() if ch not in " -")


def client_key(host: str | None) -> str:
    """The rate-limit key of a peer address: IPv4 as is, IPv6 by its /64 (one site's block)."""
    if not host:
        return "unknown"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host
    if isinstance(address, ipaddress.IPv6Address):
        if address.ipv4_mapped is not None:
            return str(address.ipv4_mapped)
        return str(ipaddress.IPv6Network((address, 64), strict=False))
    return str(address)


#: Keys kept by a limiter before idle ones are forgotten.
_PRUNE_AT = 4096


class SlidingWindowLimiter:
    """At most ``limit`` events per ``window_s`` for each key."""

    def __init__(self, limit: int, window_s: float = 60.0) -> None:
        self.limit = limit
        self.window_s = window_s
        self._events: dict[str, deque[float]] = {}

    def hit(self, key: str, now: float) -> None:
        if len(self._events) > _PRUNE_AT:
            horizon = now - self.window_s
            for idle in [k for k, e in self._events.items() if not e or e[-1] <= horizon]:
                del self._events[idle]
        events = self._events.setdefault(key, deque())
        while events and events[0] <= now - self.window_s:
            events.popleft()
        if len(events) >= self.limit:
            retry = events[0] + self.window_s - now
            raise RateLimited(
                f"too many pairing attempts: at most {self.limit} per {self.window_s:.0f} s; "
                f"try again in {retry:.0f} s",
                retry,
            )
        events.append(now)


class PairingBook:
    """Issues and redeems pairing codes."""

    def __init__(self, ttl_s: float, attempts_per_minute: int) -> None:
        self.ttl_s = ttl_s
        self._codes: dict[str, PairingCode] = {}
        self._per_client = SlidingWindowLimiter(attempts_per_minute)
        self._lock = threading.Lock()

    def issue(self, session_id: str, now: float | None = None) -> PairingCode:
        """A new code for ``session_id``; earlier unused codes of that session stop working."""
        now = time.time() if now is None else now
        with self._lock:
            for code in [c for c, p in self._codes.items() if p.session_id == session_id]:
                del self._codes[code]
            while True:
                text = "".join(secrets.choice(ALPHABET) for _ in range(CODE_LENGTH))
                if text not in self._codes:
                    break
            pairing = PairingCode(text, session_id, now + self.ttl_s)
            self._codes[text] = pairing
        return pairing

    def redeem(self, code: str, client: str, now: float | None = None) -> PairingCode:
        """Consume ``code``. Raises :class:`RateLimited` or :class:`PairingRejected`."""
        now = time.time() if now is None else now
        text = normalise_code(code)
        with self._lock:
            self._per_client.hit(client, now)
            pairing = self._codes.get(text)
            if pairing is None or pairing.expires_at <= now:
                self._codes.pop(text, None)
                raise PairingRejected(
                    "pairing code not valid: it is wrong, already used or expired; "
                    "ask the experimenter for a new one"
                )
            del self._codes[text]
        return pairing
