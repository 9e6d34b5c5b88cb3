"""Threshold sessions in the session service: the stimuli of two-interval trials, and the
QUEST+ state (:mod:`backend.store.threshold`, docs/adaptive.md). Planning runs through
:meth:`~backend.store.service_adaptive.AdaptiveService.plan_next`, which dispatches on the
chooser's kind.
"""

from __future__ import annotations

from pathlib import Path

from backend.store import adaptive, repository, threshold
from backend.store.interval_rows import export_intervals
from backend.store.service_core import ServiceCore
from backend.study.adaptive.lab_threshold import ThresholdDesign
from backend.study.errors import NotFound


class ThresholdService(ServiceCore):
    """Reading threshold sessions (experimenter side: these hold the stimuli)."""

    def trial_intervals(self, session_id: str, trial_id: str) -> threshold.Intervals | None:
        """The two stimuli a trial presents, or None for a one-stimulus trial.

        Raises:
            NotFound: no such session or trial.
        """
        with self._lock:
            repository.trial(self._connection, session_id, trial_id)
            return threshold.intervals_of(self._connection, trial_id)

    def session_intervals(self, session_id: str) -> dict[str, threshold.Intervals]:
        """Every two-interval trial of the session, by trial id (empty for other sessions)."""
        with self._lock:
            repository.session(self._connection, session_id)
            return threshold.session_intervals(self._connection, session_id)

    def threshold_state(self, session_id: str) -> tuple[ThresholdDesign, adaptive.ChooserRow]:
        """A threshold session's design and its persisted QUEST+ state.

        Raises:
            NotFound: no such session, or it is not a threshold session.
        """
        session, design, row = self._chooser_state(session_id)
        if not isinstance(design, ThresholdDesign) or row is None:
            raise NotFound(
                f"session {session_id} runs {session.experiment!r}, not a threshold design; "
                "threshold designs are the experiment files of kind = 'threshold'"
            )
        return design, row

    def threshold_design(self, session_id: str) -> ThresholdDesign | None:
        """The session's threshold design, None for any other session (cached: cheap).

        Raises:
            NotFound: no such session.
        """
        with self._lock:
            design = self._design_of(repository.session(self._connection, session_id))
        return design if isinstance(design, ThresholdDesign) else None

    def export_session_intervals_csv(self, session_id: str, out_dir: Path) -> Path | None:
        """Write ``<participant>_<experiment>_<date>_intervals.csv`` (both stimuli, order and
        answer of each two-interval trial, :mod:`backend.store.interval_rows`); None for a
        session without two-interval trials."""
        with self._lock:
            return export_intervals(self._connection, session_id, Path(out_dir))
