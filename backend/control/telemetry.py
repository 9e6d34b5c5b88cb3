"""The full-rate trial recording and its link-quality summary.

:class:`TrialRecorder` preallocates a buffer of rows for ``max_trial_s`` at the loop rate, each
row the trace columns (``backend/model/trace.py``) packed in schema order; the loop writes one
row per tick (one ``struct`` call), the recording reads the buffer back as one numpy column per
trace column, and past capacity the recorder stops and marks the recording truncated. Beside the
rows it counts what the trial's quality needs: ticks with a new sample, the longest gap between
new samples, saturated ticks, and the link's bad frames and CRC errors over the trial. A trial
that renders a model on the host also records each component's torque, one column per component
named after it (``torque_<name>``, N·m).
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from backend.hardware.device import LinkCounters
from backend.model.trace import TRACE_DTYPES

#: Ticks :meth:`TrialRecorder.record` queues before it packs and counts them in one go.
RECORD_BATCH = 256
#: A queued tick's fields after the trace columns (then the component torques).
_QUEUED_NAMES = (*TRACE_DTYPES, "now", "new_sample", "saturated")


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

    def __reduce__(self) -> tuple[type[TrialRecording], tuple[object, ...]]:
        """Pickled as its fields, given again to the constructor: it crosses the controller
        process's pipe, and a frozen class compiled by mypyc cannot be restored field by
        field (``backend/compiled.py``)."""
        fields = (self.trial_key, self.columns, self.truncated, self.quality)
        return (TrialRecording, (*fields, self.renderer, self.render_rate_hz))


def _queued_layout(
    types: list[np.dtype[Any]], names: list[str], component_columns: tuple[str, ...]
) -> tuple[str, np.dtype[Any], np.dtype[Any]]:
    """How :meth:`TrialRecorder.record` queues a tick: the trace columns, then the loop time
    [s] and the new-sample and saturated marks, then the component torques. Returns its
    ``struct`` format (no byte order), its numpy dtype, and the dtype of its row fields where
    they lie in it (``names``, the recording's fields: a view that copies rows in one go)."""
    trace = len(TRACE_DTYPES)
    chars = [t.char for t in types]
    fmt = "".join(chars[:trace]) + "d??" + "d" * len(component_columns)
    queued = [*types[:trace], np.dtype(np.float64), *[np.dtype(np.bool_)] * 2]
    dtype = np.dtype(
        [(n, t.newbyteorder("<")) for n, t in zip(_QUEUED_NAMES, queued, strict=True)]
        + [(n, np.dtype("<f8")) for n in component_columns]
    )
    fields: Mapping[str, tuple[Any, ...]] = dtype.fields or {}
    view: Any = {
        "names": names,
        "formats": [dtype[n] for n in names],
        "offsets": [fields[n][1] for n in names],
        "itemsize": dtype.itemsize,
    }
    return fmt, dtype, np.dtype(view)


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
        self.component_columns = component_columns
        # One packed row per tick (little-endian, no padding): the trace columns' types in
        # schema order, then a float64 per component; the same layout as a numpy record.
        types = [np.dtype(t) for t in TRACE_DTYPES.values()]
        types += [np.dtype(np.float64)] * len(component_columns)
        names = [*TRACE_DTYPES, *component_columns]
        self._row = struct.Struct("<" + "".join(t.char for t in types))
        self._dtype = np.dtype(
            [(n, t.newbyteorder("<")) for n, t in zip(names, types, strict=True)]
        )
        self._buffer = bytearray(self._row.size * capacity)
        self._no_torques = (0.0,) * len(component_columns)
        self._components = len(component_columns)
        self._queued_format, self._queued_dtype, self._queued_rows = _queued_layout(
            types, names, component_columns
        )
        self._queue: list[tuple[float | int | bool, ...]] = []
        self._batches: dict[int, struct.Struct] = {}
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
        self.flush()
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
        """:meth:`append` with the trace columns as one tuple, in schema order."""
        self.flush()
        i = self.rows
        if i >= self.capacity:
            self.truncated = True
            return
        row = self._row
        if torques:
            if len(torques) != len(self.component_columns):
                raise ValueError(
                    f"{len(torques)} component torques for {len(self.component_columns)} columns"
                )
            row.pack_into(self._buffer, i * row.size, *values, *torques)
        else:
            row.pack_into(self._buffer, i * row.size, *values, *self._no_torques)
        self.rows = i + 1

    def record(
        self, values: tuple[float | int | bool, ...], torques: tuple[float, ...] = ()
    ) -> None:
        """One tick, the loop's call: :meth:`count` and :meth:`row` in one. ``values`` are the
        trace columns in schema order, then the loop time [s], whether the sample is new and
        whether the command saturated; ``torques`` the component torques [N·m] (none: 0
        each). Queued, and packed and counted in batches (:meth:`flush`)."""
        if torques:
            if len(torques) != self._components:
                raise ValueError(f"{len(torques)} component torques for {self._components} columns")
            values += torques
        elif self._components:
            values += self._no_torques
        queue = self._queue
        queue.append(values)
        if len(queue) >= RECORD_BATCH:
            self.flush()

    def flush(self) -> None:
        """Pack and count the ticks :meth:`record` queued (the loop's thread, or a caller
        once the loop has stopped writing)."""
        queue = self._queue
        if not queue:
            return
        self._queue = []
        n = len(queue)
        batch = self._batches.get(n)
        if batch is None:
            batch = self._batches[n] = struct.Struct("<" + self._queued_format * n)
        packed = bytearray(batch.size)
        batch.pack_into(packed, 0, *itertools.chain.from_iterable(queue))
        ticks = np.frombuffer(packed, self._queued_dtype)
        self._count(ticks)
        take = min(n, self.capacity - self.rows)
        if take < n:
            self.truncated = True
        if take > 0:
            rows = np.frombuffer(self._buffer, self._dtype)
            rows[self.rows : self.rows + take] = ticks.view(self._queued_rows)[:take]
            self.rows += take

    def _count(self, ticks: npt.NDArray[np.void]) -> None:
        """:meth:`count` for a batch of queued ticks."""
        self.ticks += len(ticks)
        self.saturated_ticks += int(np.count_nonzero(ticks["saturated"]))
        new = ticks["now"][ticks["new_sample"]]
        if not len(new):
            return
        self.new_samples += len(new)
        if self._last_new_s is not None:
            new = np.concatenate(([self._last_new_s], new))
        if len(new) > 1:
            self.longest_gap_s = max(self.longest_gap_s, float(np.diff(new).max()))
        self._last_new_s = float(new[-1])

    def quality(self, link_now: LinkCounters | None = None) -> dict[str, float]:
        """The quality summary so far (``link_now`` stands in for a missing end count; call
        once the loop has stopped writing, as it counts what is queued)."""
        self.flush()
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

    def recorded_seconds(self) -> float:
        """Time [s] from the first row to the last so far (queued ones too); any thread may
        ask."""
        queue = self._queue  # (a flush swaps in a new list and leaves this one whole)
        rows = self.rows
        t = np.frombuffer(self._buffer, self._dtype, count=rows)["t"]
        times = [*t[:1].tolist(), *t[rows - 1 :].tolist()] if rows else []
        if rows < self.capacity:
            queued = queue[: self.capacity - rows]
            times += [queued[0][0], queued[-1][0]] if queued else []
        if len(times) < 2:
            return 0.0
        return float(times[-1] - times[0])

    def recording(self, link_now: LinkCounters | None = None) -> TrialRecording:
        """Copies of the filled rows (call once the loop has stopped writing)."""
        self.flush()
        rows = np.frombuffer(self._buffer, self._dtype, count=self.rows)
        columns = {
            name: rows[name].astype(rows.dtype[name].newbyteorder("="))
            for name in rows.dtype.names or ()
        }
        return TrialRecording(
            self.trial_key,
            columns,
            self.truncated,
            self.quality(link_now),
            self.renderer,
            self.render_rate_hz,
        )
