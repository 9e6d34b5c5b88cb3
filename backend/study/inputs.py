"""Checks of the values a session is created and driven with, independent of its state.

Each failure raises :class:`~backend.study.errors.InvalidInput` naming the field and what it
accepts. :data:`PARTICIPANT_PATTERN` is also the API's pattern for the participant field.
"""

from __future__ import annotations

import re
from typing import Final

from backend.study.errors import InvalidInput

#: A pseudonymous participant code: 1–32 letters, digits, ``_`` or ``-``, starting with a letter
#: or digit (no names, no spaces).
PARTICIPANT_PATTERN: Final = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$"
MAX_TEXT: Final = 2000
MAX_KEY: Final = 200
_PARTICIPANT = re.compile(PARTICIPANT_PATTERN)


def participant_code(value: object) -> str:
    if not isinstance(value, str) or not _PARTICIPANT.fullmatch(value):
        raise InvalidInput(
            "participant",
            f"must be a pseudonymous code of 1–32 letters, digits, '_' or '-' starting with a "
            f"letter or digit (no names, no spaces), got {value!r}",
            PARTICIPANT_PATTERN,
        )
    return value


def seed(value: object) -> int | None:
    if value is not None and (
        isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63
    ):
        raise InvalidInput("seed", f"must be an integer, got {value!r}", "0 ≤ seed < 2**63")
    return value


def text(value: object, field: str, what: str) -> str:
    """A non-empty text of at most :data:`MAX_TEXT` characters, stripped."""
    accepted = f"a non-empty text of 1–{MAX_TEXT} characters"
    if not isinstance(value, str) or not value.strip():
        raise InvalidInput(field, f"{what} must be a non-empty text", accepted)
    if len(value) > MAX_TEXT:
        raise InvalidInput(field, f"{what} is {len(value)} characters", accepted)
    return value.strip()


def idempotency_key(value: object) -> str:
    if not isinstance(value, str) or not 1 <= len(value) <= MAX_KEY:
        raise InvalidInput(
            "idempotency_key",
            f"must be a client-generated text, got {value!r}",
            f"1–{MAX_KEY} characters",
        )
    return value
