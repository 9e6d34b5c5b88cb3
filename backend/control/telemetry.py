"""The full-rate trial recording and its link-quality summary.

:class:`TrialRecorder` preallocates one numpy column per trace column (``backend/model/trace.py``)
for ``max_trial_s`` at the loop rate; the loop hands it one row per tick, which it gathers in a
flat list and writes into the columns every :data:`FLUSH_ROWS` rows; past capacity it stops
and marks the recording truncated. Beside the rows it counts what the trial's quality needs:
ticks with a new sample, the longest gap between new samples, saturated ticks, and the link's
bad frames and CRC errors over the trial. A trial that renders a model on the host also records
each component's torque, one column per component named after it (``torque_<name>``, N·m).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from backend.hardware.device import LinkCounters
from backend.model.trace import TRACE_DTYPES

#: Rows a recorder gathers in a list before it writes them into its columns in one go.
FLUSH_ROWS = 500


@dataclass(frozen=True)
class TrialRecording:
    """A trial's full-rate telemetry and how good its link was.

    Attributes:
        trial_key: the key given to ``start_trial``.
        columns: the trace columns of ``backend.model.trace.TRACE_DTYPES``: ``t`` (device s),
            ``phi`` (rad), ``phi_dot`` (rad/s), ``theta`` (rad), ``torque`` (presented T, N·m),
            ``torque_commanded`` (the T the saturated command presents, N·m), ``command`` (A),
            ``phase`` (int8, 1 stick, 0 slip), ``flags`` (uint32, ControlFlag bits); then, for a
            model rendered on the host, one float64 column per component, ``torque_<name>``
            (its torque T_i [N·m], in model order; they sum to ``torque``).
        truncated: the trial outlasted the buffer; the rows stop at its capacity.
        quality: ``ticks``, ``new_sample_fraction`` (0–1), ``longest_gap_ms`` (longest time
            between two new samples, ms), ``bad_frames`` and ``crc_errors`` (the link's, during
            the trial), ``saturated_ticks``, ``degraded`` (1.0 if the new-sample fraction is
            below the profile's ``quality.min_new_sample_fraction``, else 0.0).
        renderer: ``"host"`` (the Python model in the loop) or ``"device"`` (the firmware).
        render_rate_hz: the renderer's step rate [Hz].
    """

    trial_key: str
    columns: dict[str, npt.NDArray[np.generic]]
    truncated: bool
    quality: Mapping[str, float] = field(default_factory=dict)
    renderer: str = "host"
    render_rate_hz: float = 0.0

    def __len__(self) -> int:
        return len(self.columns["t"])


class TrialRecorder:
    """Preallocated full-rate columns for one trial. Written by the loop thread only.

    Args:
        trial_key: the trial's key.
        capacity: rows to hold.
        min_new_sample_fraction: below this fraction of ticks with a new sample the trial is
            ``degraded``.
        renderer: ``"host"`` or ``"device"``; render_rate_hz: its rate [Hz].
        component_columns: the per-component torque columns (``RenderModel.columns``), in the
            order of the ``torques`` given to :meth:`append`; empty if none are recorded.
    """

    def __init__(
        self,
        trial_key: str,
        capacity: int,
        min_new_sample_fraction: float = 0.9,
        renderer: str = "host",
        render_rate_hz: float = 0.0,
        component_columns: tuple[str, ...] = (),
    ) -> None:
        self.trial_key = trial_key
        self.capacity = capacity
        self.min_new_sample_fraction = min_new_sample_fraction
        self.renderer = renderer
        self.render_rate_hz = render_rate_hz
        clash = sorted(set(component_columns) & set(TRACE_DTYPES))
        if clash or len(set(component_columns)) != len(component_columns):
            raise ValueError(
                f"component torque columns must be unique and not trace columns, got "
                f"{', '.join(component_columns)}"
            )
        self._columns = {
            name: np.zeros(capacity, dtype=dtype) for name, dtype in TRACE_DTYPES.items()
        }
        self._components = tuple(np.zeros(capacity, np.float64) for _ in component_columns)
        self.component_columns = component_columns
        self._all_columns = (*self._columns.values(), *self._components)
        self._no_torques = (0.0,) * len(component_columns)
        #: The values of the rows appended, not yet in the columns (at most FLUSH_ROWS rows).
        self._pending: list[float | int] = []
        self._flushed = 0
        self.rows = 0
        self.truncated = False
        self.ticks = 0
        self.new_samples = 0
        self.saturated_ticks = 0
        self.longest_gap_s = 0.0
        self._last_new_s: float | None = None
        self.link_start: LinkCounters | None = None
        self.link_end: LinkCounters | None = None

    def count(self, now_s: float, new_sample: bool, saturated: bool) -> None:
        """Count one tick at loop time ``now_s`` [s] for the quality summary."""
        self.ticks += 1
        if saturated:
            self.saturated_ticks += 1
        if new_sample:
            self.new_samples += 1
            if self._last_new_s is not None:
                self.longest_gap_s = max(self.longest_gap_s, now_s - self._last_new_s)
            self._last_new_s = now_s

    def append(
        self,
        t: float,
        phi: float,
        phi_dot: float,
        theta: float,
        torque: float,
        torque_commanded: float,
        command: float,
        phase: int,
        flags: int,
        torques: tuple[float, ...] = (),
    ) -> None:
        """One row: the trace columns in schema order, then the component torques [N·m] (a
        row without them, e.g. a tick whose update did not run, records 0 for each)."""
        self.row((t, phi, phi_dot, theta, torque, torque_commanded, command, phase, flags), torques)

    def row(self, values: tuple[float | int, ...], torques: tuple[float, ...] = ()) -> None:
        """:meth:`append` with the trace columns as one tuple, in schema order (the loop's
        call: the values wait in a flat list and go into the columns :data:`FLUSH_ROWS` rows
        at a time)."""
        i = self.rows
        if i >= self.capacity:
            self.truncated = True
            return
        if torques and len(torques) != len(self._components):
            raise ValueError(
                f"{len(torques)} component torques for {len(self._components)} columns"
            )
        pending = self._pending
        pending.extend(values)
        if torques:
            pending.extend(torques)
        elif self._components:
            pending.extend(self._no_torques)
        self.rows = i + 1
        if i + 1 - self._flushed >= FLUSH_ROWS:
            self._flush()

    def _flush(self) -> None:
        """Move the waiting rows into the columns (float64 holds each value exactly, the
        phase's and the flags' integers too, so the cast to the column's type is exact)."""
        pending = self._pending
        if not pending:
            return
        columns = self._all_columns
        block = np.array(pending, dtype=np.float64).reshape(-1, len(columns))
        end = self._flushed + len(block)
        for j, column in enumerate(columns):
            column[self._flushed : end] = block[:, j]
        self._flushed = end
        pending.clear()

    def quality(self, link_now: LinkCounters | None = None) -> dict[str, float]:
        """The quality summary so far (``link_now`` stands in for a missing end count)."""
        start = self.link_start or LinkCounters()
        end = self.link_end or link_now or start
        fraction = self.new_samples / self.ticks if self.ticks else 0.0
        return {
            "ticks": float(self.ticks),
            "new_sample_fraction": fraction,
            "longest_gap_ms": self.longest_gap_s * 1e3,
            "bad_frames": float(end.bad_frames - start.bad_frames),
            "crc_errors": float(end.crc_errors - start.crc_errors),
            "saturated_ticks": float(self.saturated_ticks),
            "degraded": 1.0 if fraction < self.min_new_sample_fraction else 0.0,
        }

    def recording(self, link_now: LinkCounters | None = None) -> TrialRecording:
        """Copies of the filled rows (call once the loop has stopped writing)."""
        self._flush()
        n = self.rows
        columns = {name: column[:n].copy() for name, column in self._columns.items()}
        for name, column in zip(self.component_columns, self._components, strict=True):
            columns[name] = column[:n].copy()
        return TrialRecording(
            self.trial_key,
            columns,
            self.truncated,
            self.quality(link_now),
            self.renderer,
            self.render_rate_hz,
        )
