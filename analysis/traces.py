"""Trial traces for the velocity/torque figures (paper Figs. 6 and 9).

Columns (docs/interfaces.md): ``t`` (s), ``phi_dot`` (rad/s), ``torque`` (N·m, the presented
T), ``phase`` (``stick``/``slip`` words or 1/0), and, for a composed render model, one torque
column per component, ``torque_<name>`` (N·m; they sum to ``torque``). Read from a
``crepitus simulate`` CSV, or from the stored telemetry of the project's data through
``backend.store.public.read_traces``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from analysis.errors import AnalysisInputError

TRACE_COLUMNS: Final = ("t", "phi_dot", "torque", "phase")
#: Columns named ``torque_…`` that are not a component's torque.
NOT_COMPONENTS: Final = ("torque_commanded",)


def component_columns(names: Iterable[str]) -> list[str]:
    """The per-component torque columns among ``names`` (``torque_<component>``), in order."""
    return [
        name for name in names
        if isinstance(name, str) and name.startswith("torque_") and name not in NOT_COMPONENTS
    ]


@dataclass(frozen=True)
class Trace:
    """``stick`` is True where the model was sticking; ``components`` maps each component's
    name to its torque [N·m] (empty for a one-torque trace)."""

    label: str
    t: np.ndarray
    phi_dot: np.ndarray
    torque: np.ndarray
    stick: np.ndarray
    components: Mapping[str, np.ndarray] = field(default_factory=dict)


def load_trace(path: Path) -> Trace:
    """Read a trace CSV.

    Raises:
        AnalysisInputError: missing file or columns, non-numeric values, unknown phase words.
    """
    if not path.is_file():
        raise AnalysisInputError(f"{path}: trace file not found")
    try:
        frame = pd.read_csv(path, dtype={"phase": str})
    except pd.errors.EmptyDataError:
        raise AnalysisInputError(f"{path}: the trace file is empty") from None
    return trace_from_columns(frame, label=path.stem, source=str(path))


def trace_from_columns(frame: pd.DataFrame, label: str, source: str) -> Trace:
    missing = [c for c in TRACE_COLUMNS if c not in frame.columns]
    if missing:
        raise AnalysisInputError(
            f"{source}: missing trace column(s) {', '.join(missing)}; a trace needs "
            f"{', '.join(TRACE_COLUMNS)}"
        )
    if frame.empty:
        raise AnalysisInputError(f"{source}: the trace has no rows")
    numbers = {}
    for name in ("t", "phi_dot", "torque"):
        values = pd.to_numeric(frame[name], errors="coerce")
        if bool(values.isna().any()):
            raise AnalysisInputError(f"{source}: trace column {name} must be numeric")
        numbers[name] = values.to_numpy(dtype=np.float64)
    phase = frame["phase"].astype("string").str.strip().str.lower()
    mapping = {"stick": True, "1": True, "slip": False, "0": False}
    unknown = sorted(set(phase.dropna().tolist()) - set(mapping))
    if unknown or bool(phase.isna().any()):
        raise AnalysisInputError(
            f"{source}: phase must be stick/slip or 1/0, got {', '.join(unknown) or 'empty'}"
        )
    stick = phase.map(mapping).to_numpy(dtype=bool)
    components = {}
    for name in component_columns(frame.columns):
        values = pd.to_numeric(frame[name], errors="coerce")
        if bool(values.isna().any()):
            raise AnalysisInputError(f"{source}: trace column {name} must be numeric")
        components[name.removeprefix("torque_")] = values.to_numpy(dtype=np.float64)
    return Trace(label, numbers["t"], numbers["phi_dot"], numbers["torque"], stick, components)


def load_stored_traces(
    path: Path,
    trial_ids: Sequence[str] = (),
    best_params: Mapping[str, float] | None = None,
    limit: int = 2,
) -> list[Trace]:
    """Traces from the project's stored telemetry (a data folder or database).

    With ``trial_ids``, exactly those trials. Otherwise up to ``limit`` rated trials of the
    combination ``best_params`` (matched on the symbols it gives), so a report shows how the
    best-rated crepitus actually moved, as in the paper's Fig. 9. None found gives no trace.

    Raises:
        AnalysisInputError: the store cannot be read or a requested trial has no trace.
    """
    from backend.store.public import read_traces

    try:
        stored = read_traces(path, list(trial_ids) if trial_ids else None)
    except (OSError, ValueError, KeyError) as error:
        raise AnalysisInputError(f"{path}: could not read stored telemetry ({error})") from None
    if not trial_ids:
        if best_params is None:
            return []
        stored = [
            s for s in stored
            if s.status == "rated"
            and all(
                key in s.params and abs(s.params[key] - value) <= 1e-9 * max(1.0, abs(value))
                for key, value in best_params.items()
            )
        ][:limit]
    traces = []
    for item in stored:
        columns = item.columns
        label = f"{item.participant}_set{item.set_number}_{item.trial_id}"
        wanted = [*TRACE_COLUMNS, *component_columns(columns)]
        frame = pd.DataFrame(
            {name: np.asarray(columns[name]) for name in wanted if name in columns}
        )
        source = f"{path} trial {item.trial_id}"
        traces.append(trace_from_columns(frame, label=label, source=source))
    return traces
