"""The core of the session service: the connection, the lock, the designs and the one "act on
a session" context every change runs in. :class:`backend.store.service.SessionService` is built
on it from its parts: the protocol (``service.py``), adaptive sessions (``service_adaptive.py``),
training answers (``service_training.py``) and telemetry, exports and the audit log
(``service_files.py``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy.typing as npt

from backend.store import adaptive, assemble, repository
from backend.store.acting import Act, TraceHandoff, hand_off
from backend.store.database import connect, write_transaction
from backend.store.migrations import migrate
from backend.store.repository import SessionRow
from backend.store.traces import TraceStore
from backend.study.adaptive.lab import (
    DEFAULT_LIMITS,
    design_from_json,
    load_all_designs,
)
from backend.study.adaptive.schema import DeviceLimits
from backend.study.design import ExperimentDesign
from backend.study.errors import NotFound
from backend.study.snapshots import (
    SessionView,
)
from backend.study.states import SessionState, require_actor

RECOVERY_REASON = "the server stopped while the trial was running (recovered at restart)"

log = logging.getLogger(__name__)

Columns = Mapping[str, npt.ArrayLike]
Quality = Mapping[str, float]


def utc_now() -> datetime:
    return datetime.now(UTC)


class ServiceCore:
    """The shared state of :class:`~backend.store.service.SessionService` (its Args)."""

    def __init__(
        self,
        db_path: Path,
        experiments_dir: Path,
        clock: Callable[[], datetime] = utc_now,
        adaptive_limits: DeviceLimits = DEFAULT_LIMITS,
        plan_in_background: bool = False,
    ) -> None:
        self._db_path = Path(db_path)
        self._traces = TraceStore(self._db_path.parent)
        self._experiments_dir = Path(experiments_dir)
        self._clock = clock
        self._lock = threading.RLock()
        self._designs: dict[str, ExperimentDesign] = {}
        self._adaptive_limits = adaptive_limits
        self._planner = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="adaptive-plan")
            if plan_in_background
            else None
        )
        self._connection = connect(self._db_path)
        migrate(self._connection)

    @property
    def db_path(self) -> Path:
        return self._db_path

    def close(self) -> None:
        if self._planner is not None:
            self._planner.shutdown(wait=True)  # a choice in progress finishes first
        with self._lock:
            self._connection.close()

    # ----------------------------------------------------------------- internals

    def _now(self) -> str:
        return (
            self._clock().astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")
        )

    def _design_of(self, session: SessionRow) -> ExperimentDesign:
        design = self._designs.get(session.session_id)
        if design is None:
            design = design_from_json(
                session.design_json, f"session {session.session_id} (stored design)"
            )
            self._designs[session.session_id] = design
        return design

    def _chooser_state(
        self, session_id: str
    ) -> tuple[SessionRow, ExperimentDesign, adaptive.ChooserRow | None]:
        """A session, its design and its persisted chooser state (None: not adaptive).

        Raises:
            NotFound: no such session.
        """
        with self._lock:
            session = repository.session(self._connection, session_id)
            return session, self._design_of(session), adaptive.read(self._connection, session_id)

    @contextmanager
    def _act(self, session_id: str, actor: str, view: bool = True) -> Iterator[Act]:
        """Act on one session: check the actor, take the lock, open the transaction, and
        hand out the session with its audit writer. With ``view``, ``act.session_view`` is the
        session as committed, read before any other writer can change it."""
        require_actor(actor)
        with self._lock:
            with write_transaction(self._connection):
                session = repository.session(self._connection, session_id)
                act = Act(self._connection, session, actor, self._now, self._design_of(session))
                if adaptive.is_adaptive(act.design):
                    act.more_planned = adaptive.more_planned(self._connection, session_id)
                yield act
            if view:
                act.set_view(self._view(session_id))

    def _hand_off(
        self, session_id: str, columns: Columns | None, quality: Quality | None
    ) -> TraceHandoff:
        with self._lock:
            running = repository.open_trial(self._connection, session_id)
        return hand_off(self._traces, running, columns, quality)

    def _view(self, session_id: str) -> SessionView:
        session = repository.session(self._connection, session_id)
        return assemble.session_view(self._connection, session, self._design_of(session))

    def _recover(self) -> None:
        with self._lock, write_transaction(self._connection):
            for session in repository.sessions_in(self._connection, SessionState.RUNNING):
                act = Act(self._connection, session, "system", self._now, self._design_of(session))
                act.recover(RECOVERY_REASON, self._traces)

    def _all_designs(self) -> tuple[dict[str, ExperimentDesign], dict[str, str]]:
        return load_all_designs(self._experiments_dir, self._adaptive_limits)

    def _open_adaptive_sessions(self) -> list[str]:
        with self._lock:
            return adaptive.sessions_to_plan(self._connection)

    def experiment_design(self, name: str) -> ExperimentDesign:
        """The valid experiment named ``name``; NotFound names the valid ones and the errors."""
        return self._load_design(name)

    def _load_design(self, name: str) -> ExperimentDesign:
        designs, errors = self._all_designs()
        if name in designs:
            return designs[name]
        problems = "".join(f"; {message}" for message in errors.values())
        raise NotFound(
            f"no valid experiment named {name!r} in {self._experiments_dir}; available: "
            f"{', '.join(sorted(designs)) or 'none'}{problems}"
        )
