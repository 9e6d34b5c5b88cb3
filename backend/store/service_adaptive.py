"""Adaptive sessions in the session service: the next trial chosen after each answer commits
(:mod:`backend.store.adaptive`, docs/adaptive.md).
"""

from __future__ import annotations

import logging

from backend.store import adaptive, repository
from backend.store.service_core import ServiceCore
from backend.store.threshold import ThresholdChoice
from backend.study.adaptive.lab import AdaptiveDesign
from backend.study.errors import NotFound

log = logging.getLogger(__name__)


def _stops(choice: adaptive.Choice | ThresholdChoice) -> bool:
    """The choice ends the session (no trial chosen)."""
    return (choice.trial if isinstance(choice, ThresholdChoice) else choice.stimulus) is None


class AdaptiveService(ServiceCore):
    """Planning and reading adaptive sessions."""

    # ----------------------------------------------------------------- adaptive sessions

    def _plan_logged(self, session_id: str) -> None:
        try:
            self.plan_next(session_id)
        except Exception:  # the next start_trial (or restart) chooses again
            log.exception("choosing the next trial of session %s failed", session_id)

    def plan_next(self, session_id: str) -> str | None:
        """Choose and append the next trial of an adaptive session that waits for one; returns
        its id (None: a grid session, a trial already planned, or the stopping rule ended the
        session). The chooser runs outside the service lock; the trial is appended in its own
        transaction, only if the answers did not change meanwhile. Idempotent."""
        for _ in range(3):  # the answers changed while the chooser ran: choose again
            with self._lock:
                session = repository.session(self._connection, session_id)
                if not adaptive.is_adaptive(self._design_of(session)):
                    return None
                row = adaptive.needs_plan(self._connection, session)
            if row is None:
                return None
            choice = adaptive.choose(row, session.participant)
            with self._act(session_id, "system", view=False) as act:
                planned = adaptive.apply(act, choice)
            if planned is not None or _stops(choice):
                return planned
        return None

    def adaptive_state(self, session_id: str) -> tuple[AdaptiveDesign, adaptive.ChooserRow]:
        """An adaptive session's design and its persisted chooser state.

        Raises:
            NotFound: no such session, or it is not an adaptive session.
        """
        session, design, row = self._chooser_state(session_id)
        if not isinstance(design, AdaptiveDesign) or row is None:
            raise NotFound(
                f"session {session_id} runs the grid design {session.experiment!r}, not an "
                "adaptive one; adaptive designs are the experiment files of kind 'optimize'"
            )
        return design, row
