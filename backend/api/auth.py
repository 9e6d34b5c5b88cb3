"""Roles and tokens: who is calling, and what they may do.

* experimenter: everything. Holds the experimenter secret (or calls from loopback when login
  is off).
* participant: a token from pairing, scoped to one session; sees only its own screen state and
  rates the current trial of that session.
* observer: a token the experimenter hands out; read-only live view.

Tokens travel as ``Authorization: Bearer <token>`` or, for WebSockets and links, ``?token=``.
The registry is thread-safe.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from dataclasses import dataclass
from enum import StrEnum


class Role(StrEnum):
    """The three kinds of caller."""

    EXPERIMENTER = "experimenter"
    PARTICIPANT = "participant"
    OBSERVER = "observer"


@dataclass(frozen=True, slots=True)
class Principal:
    """An authenticated caller; ``session_id`` is set for participants only."""

    role: Role
    session_id: str | None = None
    expires_at: float | None = None  # time.time() seconds


class AuthError(Exception):
    """No token or an unknown/expired one (401)."""


class Forbidden(Exception):
    """The caller's role may not do this (403)."""


def new_secret() -> str:
    """A fresh experimenter secret, 128 bits in URL-safe text."""
    return secrets.token_urlsafe(16)


class TokenRegistry:
    """Issued participant and observer tokens with their expiry. Thread-safe."""

    def __init__(self, experimenter_secret: str, auth_required: bool) -> None:
        self._secret = experimenter_secret
        self.auth_required = auth_required
        self._tokens: dict[str, Principal] = {}
        self._lock = threading.Lock()

    @property
    def experimenter_secret(self) -> str:
        return self._secret

    def issue(self, principal: Principal) -> str:
        token = secrets.token_urlsafe(24)
        with self._lock:
            self._tokens[token] = principal
        return token

    def revoke_session(self, session_id: str) -> int:
        """Drop every participant token of ``session_id``; returns how many."""
        with self._lock:
            gone = [t for t, p in self._tokens.items() if p.session_id == session_id]
            for token in gone:
                del self._tokens[token]
        return len(gone)

    def count_session(self, session_id: str, now: float | None = None) -> int:
        """How many unexpired participant tokens ``session_id`` has (paired tablets)."""
        now = time.time() if now is None else now
        with self._lock:
            return sum(
                1
                for p in self._tokens.values()
                if p.session_id == session_id and (p.expires_at is None or p.expires_at > now)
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
        with self._lock:
            principal = self._tokens.get(token)
            expires_at = principal.expires_at if principal is not None else None
            if expires_at is not None and expires_at <= now:
                del self._tokens[token]
                principal = None
        if principal is None:
            raise AuthError("unknown or expired token: pair again or log in with the secret")
        return principal
