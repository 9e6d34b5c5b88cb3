"""Errors of the study engine and the store.

Every message says what was wrong and what is accepted. The API maps them to HTTP status codes:
:class:`NotFound` → 404, :class:`InvalidTransition` and :class:`IdempotencyConflict` → 409,
:class:`RatingRejected` and :class:`DesignError` → 422.
"""

from __future__ import annotations


class StudyError(Exception):
    """Base class of every study and store error; ``str(error)`` is a complete sentence."""


class NotFound(StudyError):
    """A session, trial or experiment that does not exist."""


class InvalidTransition(StudyError):
    """An action that the session's or trial's current state does not allow."""


class RatingRejected(StudyError):
    """A rating value that is not a number on the experiment's scale grid."""


class IdempotencyConflict(StudyError):
    """An idempotency key reused for a different submission."""


class DesignError(StudyError):
    """An experiment file that does not satisfy the schema; names the file and the field."""
