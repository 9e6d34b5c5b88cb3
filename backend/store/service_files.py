"""Telemetry, exports and the audit log of the session service."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from backend.store import records, repository
from backend.store.acting import TraceHandoff
from backend.store.answer_rows import export_answers
from backend.store.export import export_ratings, trace_export_name
from backend.store.quality import parse_quality
from backend.store.rows import export_rows
from backend.store.service_core import ServiceCore
from backend.store.traces import validate_columns
from backend.study.errors import NotFound
from backend.study.snapshots import (
    AuditEntry,
)

log = logging.getLogger(__name__)

Columns = Mapping[str, npt.ArrayLike]
Quality = Mapping[str, float]


class FilesService(ServiceCore):
    """Trial traces, CSV exports and the audit log."""

    # ----------------------------------------------------------------- telemetry

    def save_telemetry(
        self, trial_id: str, columns: Columns, quality: Quality | None = None
    ) -> None:
        """Store a trial's full-rate trace as ``traces/<session>/<trial>.npz`` and its link
        quality, for a trial that ended without them. The file is written without holding the
        service lock, so ratings are not delayed; only the linking row is.

        Args:
            columns: ``t, phi, phi_dot, theta, torque, command, phase, flags`` and any further
                numeric columns (e.g. ``torque_commanded``), 1-D and equally long.
            quality: ``ticks, new_sample_fraction, longest_gap_ms, bad_frames, crc_errors,
                saturated_ticks, degraded`` (see :class:`~backend.study.snapshots.TrialQuality`).

        Raises:
            NotFound: unknown trial. StudyError: bad columns or quality, or telemetry already
                stored.
        """
        arrays = validate_columns(trial_id, columns)
        parsed = None if quality is None else parse_quality(trial_id, quality)
        with self._lock:
            trial = repository.trial_by_id(self._connection, trial_id)
            if trial is None:
                raise NotFound(f"no trial {trial_id!r} to attach telemetry to")
            records.require_no_telemetry(self._connection, trial_id)
        path = self._traces.save(trial.session_id, trial_id, arrays)
        handoff = TraceHandoff(trial_id=trial_id, path=path, rows=len(arrays["t"]), quality=parsed)
        with self._act(trial.session_id, "system", view=False) as act:
            records.require_no_telemetry(self._connection, trial_id)
            after = act.link(trial_id, handoff)
            act.audit("save_telemetry", {}, after, trial_id=trial_id, detail=path)

    def load_telemetry(self, trial_id: str) -> dict[str, npt.NDArray[np.generic]]:
        """The stored trace of a trial, by column name."""
        with self._lock:
            path = records.telemetry_path(self._connection, trial_id)
        if path is None:
            raise NotFound(f"no telemetry stored for trial {trial_id!r}")
        return self._traces.load(path)

    # ----------------------------------------------------------------- export and audit

    def export_session_csv(self, session_id: str, out_dir: Path) -> Path:
        """Write ``<participant>_<experiment>_<date>.csv`` (one row per trial); never
        overwrites: an existing name gets ``_2``, ``_3``, …"""
        with self._lock:
            session = repository.session(self._connection, session_id)
            rows = export_rows(self._connection, session_id)
        return export_ratings(session, rows, Path(out_dir))

    def export_session_answers_csv(self, session_id: str, out_dir: Path) -> Path | None:
        """Write the answers CSV of a session with questions
        (``<participant>_<experiment>_<date>_answers.csv``, :mod:`backend.store.answer_rows`);
        None when its experiment asks none."""
        with self._lock:
            return export_answers(self._connection, session_id, Path(out_dir))

    def export_trial_trace_csv(self, trial_id: str, out_dir: Path) -> Path:
        """Write one trial's trace as CSV
        (``<participant>_<experiment>_<date>_trial<NN>_<trial_id>.csv``, phase as words)."""
        with self._lock:
            stem, path = trace_export_name(self._connection, trial_id)
        return self._traces.export_csv(path, Path(out_dir), stem)

    def audit_log(self, session_id: str) -> list[AuditEntry]:
        """The session's audit entries, oldest first. There is no API to change them."""
        with self._lock:
            repository.session(self._connection, session_id)
            return records.audit(self._connection, session_id)
