"""Roles and tokens: who is calling, and what they may do.

* experimenter: everything. Holds the experimenter secret (or calls from loopback when login
  is off).
* participant: a token from pairing, scoped to one session; sees only its own screen state and
  rates the current trial of that session.
* observer: a token the experimenter hands out; read-only live view.

Tokens travel only as ``Authorization: Bearer <token>``, never in a URL (URLs end up in logs,
histories and Referer headers). Where a header cannot be sent (a download link, the browser's
WebSocket) the caller first trades its header for a short-lived single-use ticket
(:mod:`backend.api.tickets`). Participant and observer tokens are kept hashed in the store
(:mod:`backend.store.tokens`), so tablets stay paired across a restart; each has a public id by
which the experimenter lists and revokes it. The registry is thread-safe.
"""

from __future__ import annotations

import hmac
import math
import secrets
import threading
import time
from dataclasses import dataclass, field, replace
from enum import StrEnum

import zxcvbn  # type: ignore[import-untyped]

from backend.store.tokens import TokenRecord, TokenStore, token_hash

#: Shortest experimenter secret accepted (characters).
MIN_SECRET_LENGTH = 16
#: Least zxcvbn strength score (0–4) of an experimenter secret: 3 is "safely unguessable".
MIN_SECRET_SCORE = 3
#: How often a token's ``last_seen_at`` is written to the store at most [s].
SEEN_WRITE_INTERVAL_S = 30.0


class Role(StrEnum):
    """The three kinds of caller."""

    EXPERIMENTER = "experimenter"
    PARTICIPANT = "participant"
    OBSERVER = "observer"


@dataclass(frozen=True, slots=True)
class Principal:
    """An authenticated caller; ``session_id`` is set for participants only.

    ``token_id`` is the public id of the participant or observer token it came with (None for
    the experimenter); it does not take part in comparisons.
    """

    role: Role
    session_id: str | None = None
    expires_at: float | None = None  # time.time() seconds
    token_id: str | None = field(default=None, compare=False)


class AuthError(Exception):
    """No token or an unknown/expired one (401)."""


class Forbidden(Exception):
    """The caller's role may not do this (403)."""


def new_secret() -> str:
    """A fresh experimenter secret, 128 bits in URL-safe text."""
    return secrets.token_urlsafe(16)


def secret_weakness(secret: str) -> str | None:
    """Why ``secret`` is too weak to guard the experimenter role, or None if it is fine.

    Refused: fewer than :data:`MIN_SECRET_LENGTH` characters, or a zxcvbn score below
    :data:`MIN_SECRET_SCORE` (repeats, sequences, dictionary words, keyboard patterns).
    """
    suggestion = f"use a freshly generated one, e.g. {new_secret()}"
    if len(secret) < MIN_SECRET_LENGTH:
        return (
            f"the experimenter secret is {len(secret)} characters; at least "
            f"{MIN_SECRET_LENGTH} are needed: {suggestion}"
        )
    score = int(zxcvbn.zxcvbn(secret[:100])["score"])
    if score < MIN_SECRET_SCORE:
        return (
            f"the experimenter secret is easy to guess (strength {score} of 4, at least "
            f"{MIN_SECRET_SCORE} needed): {suggestion}"
        )
    return None


@dataclass(slots=True)
class _Entry:
    record: TokenRecord
    seen_written: float  # when last_seen_at was last written to the store


class TokenRegistry:
    """Issued participant and observer tokens with their expiry. Thread-safe.

    Without a store (unit tests) the tokens live in memory only; :meth:`attach` loads the
    store's active tokens and writes every later change through to it.
    """

    def __init__(self, experimenter_secret: str, auth_required: bool) -> None:
        self._secret = experimenter_secret
        self.auth_required = auth_required
        self._by_hash: dict[str, _Entry] = {}
        self._store: TokenStore | None = None
        self._lock = threading.Lock()

    @property
    def experimenter_secret(self) -> str:
        return self._secret

    def attach(self, store: TokenStore, now: float | None = None) -> int:
        """Keep tokens in ``store`` from now on, and load its unexpired ones; returns how many."""
        now = time.time() if now is None else now
        records = store.active(now)
        with self._lock:
            self._store = store
            for record in records:
                self._by_hash[record.token_hash] = _Entry(record, record.last_seen_at or 0.0)
        return len(records)

    def detach(self) -> TokenStore | None:
        with self._lock:
            store, self._store = self._store, None
            self._by_hash.clear()
        return store

    def issue(self, principal: Principal, now: float | None = None) -> str:
        """A new token for ``principal`` (participant or observer), stored hashed."""
        now = time.time() if now is None else now
        token = secrets.token_urlsafe(24)
        record = TokenRecord(
            token_id="k" + secrets.token_hex(6),
            token_hash=token_hash(token),
            role=principal.role.value,
            session_id=principal.session_id,
            created_at=now,
            expires_at=math.inf if principal.expires_at is None else principal.expires_at,
        )
        with self._lock:
            if self._store is not None:
                self._store.add(record)  # committed before the token is handed out
            self._by_hash[record.token_hash] = _Entry(record, now)
        return token

    def tokens(
        self, role: Role, session_id: str | None = None, now: float | None = None
    ) -> list[TokenRecord]:
        """Unexpired tokens of ``role`` (and of ``session_id`` if given), oldest first."""
        now = time.time() if now is None else now
        with self._lock:
            found = [
                e.record
                for e in self._by_hash.values()
                if e.record.role == role.value
                and e.record.expires_at > now
                and (session_id is None or e.record.session_id == session_id)
            ]
        return sorted(found, key=lambda r: (r.created_at, r.token_id))

    def revoke(
        self, token_id: str, role: Role, session_id: str | None = None, now: float | None = None
    ) -> bool:
        """Revoke one token by its public id (of ``role``, and ``session_id`` if given)."""
        now = time.time() if now is None else now
        with self._lock:
            match = [
                h
                for h, e in self._by_hash.items()
                if e.record.token_id == token_id
                and e.record.role == role.value
                and (session_id is None or e.record.session_id == session_id)
            ]
            self._drop(match, now)
        return bool(match)

    def revoke_session(self, session_id: str, now: float | None = None) -> int:
        """Revoke every participant token of ``session_id`` at once; returns how many."""
        now = time.time() if now is None else now
        with self._lock:
            gone = [h for h, e in self._by_hash.items() if e.record.session_id == session_id]
            self._drop(gone, now)
        return len(gone)

    def expire_session(self, session_id: str, at: float) -> int:
        """Make the participant tokens of ``session_id`` expire at ``at`` at the latest."""
        with self._lock:
            hashes = [h for h, e in self._by_hash.items() if e.record.session_id == session_id]
            for h in hashes:
                entry = self._by_hash[h]
                entry.record = replace(entry.record, expires_at=min(entry.record.expires_at, at))
            if self._store is not None:
                self._store.set_expiry([self._by_hash[h].record.token_id for h in hashes], at)
        return len(hashes)

    def _drop(self, hashes: list[str], now: float) -> None:
        if self._store is not None:
            self._store.revoke([self._by_hash[h].record.token_id for h in hashes], now)
        for h in hashes:
            del self._by_hash[h]

    def count_session(self, session_id: str, now: float | None = None) -> int:
        """How many unexpired participant tokens ``session_id`` has (paired tablets)."""
        return len(self.tokens(Role.PARTICIPANT, session_id, now))

    def is_active(self, token_id: str, now: float | None = None) -> bool:
        """Whether the token with public id ``token_id`` is still valid."""
        now = time.time() if now is None else now
        with self._lock:
            return any(
                e.record.token_id == token_id and e.record.expires_at > now
                for e in self._by_hash.values()
            )

    def resolve(self, token: str | None, now: float | None = None) -> Principal:
        """The caller behind ``token``. Raises :class:`AuthError` if it is not valid."""
        if not token:
            if self.auth_required:
                raise AuthError(
                    "login required: send 'Authorization: Bearer <token>' with the experimenter "
                    "secret, a participant token from POST /api/pair, or an observer token"
                )
            return Principal(Role.EXPERIMENTER)
        if hmac.compare_digest(token.encode(), self._secret.encode()):
            return Principal(Role.EXPERIMENTER)
        now = time.time() if now is None else now
        hashed = token_hash(token)
        with self._lock:
            entry = self._by_hash.get(hashed)
            if entry is not None and entry.record.expires_at <= now:
                del self._by_hash[hashed]
                entry = None
            if entry is None:
                raise AuthError("unknown or expired token: pair again or log in with the secret")
            record = entry.record
            entry.record = replace(record, last_seen_at=now)
            if self._store is not None and now - entry.seen_written >= SEEN_WRITE_INTERVAL_S:
                entry.seen_written = now
                self._store.touch(record.token_id, now)
        expires = None if math.isinf(record.expires_at) else record.expires_at
        return Principal(Role(record.role), record.session_id, expires, record.token_id)
