"""Errors of the study engine and the store.

Every message says what was wrong and what is accepted. The API maps them to HTTP status codes:
:class:`NotFound` → 404, :class:`InvalidTransition` and :class:`IdempotencyConflict` → 409,
:class:`InvalidInput`, :class:`RatingRejected` and :class:`DesignError` → 422.
"""

from __future__ import annotations


class StudyError(Exception):
    """Base class of every study and store error; ``str(error)`` is a complete sentence."""


class NotFound(StudyError):
    """A session, trial or experiment that does not exist."""


class InvalidTransition(StudyError):
    """An action that the session's or trial's current state does not allow."""


class InvalidInput(StudyError):
    """A value that is malformed whatever the state (a participant code, a seed, a text).

    Attributes:
        field: the input's name, e.g. ``participant``.
        accepted: what the field accepts (for a pattern, the regular expression).
    """

    def __init__(self, field: str, message: str, accepted: str) -> None:
        super().__init__(f"{field}: {message}; accepted: {accepted}")
        self.field = field
        self.accepted = accepted


class RatingRejected(StudyError):
    """A rating value that is not a number on the experiment's scale grid."""


class IdempotencyConflict(StudyError):
    """An idempotency key reused for a different submission."""


class DesignError(StudyError):
    """An experiment file that does not satisfy the schema; names the file and the field."""
