"""Participant and observer tokens, kept across restarts: only their SHA-256 is stored.

A tablet paired before a crash keeps working after the restart; a token read from a stolen
database file is useless, because only its hash is there. Each row has a public ``token_id``
(shown in the console and used to revoke), the role, the session (participants), the expiry and
when it was last seen. Revoked tokens keep their row (``revoked_at``) for the record.

Its own connection to the session database (WAL: readers and writers of the session service
are not blocked); every write is one ``BEGIN IMMEDIATE … COMMIT``, so an issued token survives
``kill -9``.
"""

from __future__ import annotations

import hashlib
import sqlite3
import threading
from dataclasses import dataclass
from pathlib import Path

from backend.store.database import connect, write_transaction
from backend.store.migrations import migrate


def token_hash(token: str) -> str:
    """The stored form of a token: hex SHA-256 of its UTF-8 text."""
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass(frozen=True, slots=True)
class TokenRecord:
    """One issued token. Times are ``time.time()`` seconds (UTC epoch)."""

    token_id: str
    token_hash: str
    role: str
    session_id: str | None
    created_at: float
    expires_at: float
    last_seen_at: float | None = None


class TokenStore:
    """The ``tokens`` table of the session database at ``db_path``. Thread-safe."""

    def __init__(self, db_path: Path) -> None:
        self._lock = threading.Lock()
        self._connection = connect(Path(db_path))
        migrate(self._connection)

    def close(self) -> None:
        with self._lock:
            self._connection.close()

    def add(self, record: TokenRecord) -> None:
        with self._lock, write_transaction(self._connection):
            self._connection.execute(
                "INSERT INTO tokens (token_id, token_hash, role, session_id, created_at,"
                " expires_at, last_seen_at) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    record.token_id,
                    record.token_hash,
                    record.role,
                    record.session_id,
                    record.created_at,
                    record.expires_at,
                    record.last_seen_at,
                ),
            )

    def active(self, now: float) -> list[TokenRecord]:
        """Every token neither revoked nor expired at ``now``."""
        with self._lock:
            rows = self._connection.execute(
                "SELECT * FROM tokens WHERE revoked_at IS NULL AND expires_at > ?"
                " ORDER BY created_at, token_id",
                (now,),
            ).fetchall()
        return [_record(row) for row in rows]

    def revoke(self, token_ids: list[str], now: float) -> None:
        if not token_ids:
            return
        with self._lock, write_transaction(self._connection):
            self._connection.executemany(
                "UPDATE tokens SET revoked_at = ? WHERE token_id = ? AND revoked_at IS NULL",
                [(now, token_id) for token_id in token_ids],
            )

    def set_expiry(self, token_ids: list[str], expires_at: float) -> None:
        if not token_ids:
            return
        with self._lock, write_transaction(self._connection):
            self._connection.executemany(
                "UPDATE tokens SET expires_at = MIN(expires_at, ?) WHERE token_id = ?",
                [(expires_at, token_id) for token_id in token_ids],
            )

    def touch(self, token_id: str, seen_at: float) -> None:
        with self._lock, write_transaction(self._connection):
            self._connection.execute(
                "UPDATE tokens SET last_seen_at = ? WHERE token_id = ?", (seen_at, token_id)
            )


def _record(row: sqlite3.Row) -> TokenRecord:
    return TokenRecord(
        token_id=row["token_id"],
        token_hash=row["token_hash"],
        role=row["role"],
        session_id=row["session_id"],
        created_at=row["created_at"],
        expires_at=row["expires_at"],
        last_seen_at=row["last_seen_at"],
    )
