"""The exported data of adaptive sessions: ``<name>.adaptive.json`` (issue 14, item 6).

One JSON document, written by ``crepitus adaptive export`` from a data folder and read by
``crepitus analyze``::

    {"format": "crepitus-adaptive-1",
     "sessions": [{"session_id": "s…", "participant": "P01", "experiment": "adaptive_best",
                   "state": {"kind": "optimize", "design": {…}, "history": [
                       {"stimulus": {"T_k": 0.1, "T_smax": 0.8, "J": 0.004},
                        "rating": 2.45, "participant": "P01"}, …]}}, …]}

``state`` is the chooser's state (``OptimizeState.to_dict()`` or ``ThresholdState.to_dict()``):
the design as run and every answer in order. A threshold answer is ``{"difference": Δ,
"comparison_first": bool, "chosen": "first" | "second"}`` (Δ in the parameter's unit). Pure.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Final

from backend.study.errors import DesignError

FORMAT: Final = "crepitus-adaptive-1"
SUFFIX: Final = ".adaptive.json"


@dataclass(frozen=True, slots=True)
class AdaptiveRecord:
    """One exported adaptive session."""

    session_id: str
    participant: str
    experiment: str
    state: dict[str, Any]

    @property
    def kind(self) -> str:
        return str(self.state["kind"])


def document(records: Iterable[AdaptiveRecord]) -> dict[str, Any]:
    """The export document of ``records``."""
    return {
        "format": FORMAT,
        "sessions": [
            {"session_id": r.session_id, "participant": r.participant,
             "experiment": r.experiment, "state": r.state}
            for r in records
        ],
    }  # fmt: skip


def parse_document(data: object, source: str) -> list[AdaptiveRecord]:
    """The sessions of an export document, each state validated (design and answers).

    Raises:
        DesignError: not this format, a missing field, or a state that does not validate
            (naming the source, the session and the field).
    """
    from pydantic import ValidationError

    from backend.study.adaptive.optimize import OptimizeState
    from backend.study.adaptive.threshold import ThresholdState

    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        raise DesignError(f"{source}: not an adaptive export (expected \"format\": \"{FORMAT}\")")
    sessions = data.get("sessions")
    if not isinstance(sessions, list):
        raise DesignError(f"{source}: sessions: must be a list of sessions")
    out = []
    for number, item in enumerate(sessions, start=1):
        where = f"{source}: sessions[{number}]"
        if not isinstance(item, Mapping):
            raise DesignError(f"{where}: must be an object")
        missing = [k for k in ("session_id", "participant", "experiment", "state") if k not in item]
        if missing:
            raise DesignError(f"{where}: missing {', '.join(missing)}")
        state = item["state"]
        kind = state.get("kind") if isinstance(state, Mapping) else None
        try:
            if kind == "optimize":
                OptimizeState.from_dict(state)
            elif kind == "threshold":
                ThresholdState.from_dict(state)
            else:
                raise DesignError(f"{where}: state.kind: must be 'optimize' or 'threshold'")
        except (ValidationError, KeyError, TypeError, ValueError) as error:
            first = str(error).splitlines()[0]
            raise DesignError(f"{where}: state does not validate: {first}") from None
        out.append(AdaptiveRecord(
            str(item["session_id"]), str(item["participant"]), str(item["experiment"]),
            dict(state),
        ))  # fmt: skip
    return out
