"""What other threads ask of the control loop, in one object.

:class:`LoopRequests` is the only state the loop shares with callers: the trial slot (the
running trial and a cut one not yet collected), the e-stop latch, the latched faults, the
clear handshake (a counter callers increment and the loop acknowledges) and the fault
listeners. Everything is replaced by assignment and read by single loads, so the loop's hot
path takes no lock; the lock only serialises the callers (and the loop's rare writes).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from backend.control.telemetry import TrialRecorder

if TYPE_CHECKING:
    from backend.control.update import Update


@dataclass(eq=False)
class Trial:
    """A running trial as the loop sees it: its update (the renderer), key and recorder.

    ``closed`` is set by the loop the first tick it no longer runs the trial.
    """

    key: str
    update: Update
    recorder: TrialRecorder | None
    closed: threading.Event = field(default_factory=threading.Event)
    cut_reason: str | None = None
    #: The device renderer of this trial was stopped (told once, at a cut or at the close).
    render_stopped: bool = False


class LoopRequests:
    """The cross-thread request object between the controller's callers and its loop."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        #: The running trial; the loop renders it while no fault or e-stop is latched.
        self.trial: Trial | None = None
        #: A trial a fault or e-stop cut, kept for ``end_trial``.
        self.cut_trial: Trial | None = None
        self.estopped = False
        self.faults: tuple[str, ...] = ()
        #: Incremented by each clear request; the loop sends the clear flag when it changes.
        self.clear_count = 0
        self.listeners: tuple[Callable[[str], None], ...] = ()

    def latch(self, reason: str) -> None:
        """Latch a fault; one entry per kind (the text before the first colon)."""
        kind = reason.split(":", 1)[0]
        with self.lock:
            if all(existing.split(":", 1)[0] != kind for existing in self.faults):
                self.faults = (*self.faults, reason)

    def estop(self) -> None:
        self.estopped = True

    def clear_estop(self) -> None:
        with self.lock:
            self.estopped = False
            self.clear_count += 1

    def clear_faults(self) -> None:
        with self.lock:
            self.faults = ()
            self.clear_count += 1

    def add_listener(self, callback: Callable[[str], None]) -> None:
        with self.lock:
            self.listeners = (*self.listeners, callback)

    def refusal(self) -> str | None:
        """Why a trial cannot start now, or None."""
        if self.estopped:
            return "e-stop is latched; clear it before starting a trial"
        if self.faults:
            return f"faults latched ({'; '.join(self.faults)}); clear them first"
        if self.trial is not None:
            return f"trial {self.trial.key!r} is running; end it first"
        return None

    def put(self, trial: Trial) -> str | None:
        """Put ``trial`` in the slot; returns the refusal instead if it cannot start."""
        with self.lock:
            refusal = self.refusal()
            if refusal is None:
                self.cut_trial = None
                self.trial = trial
            return refusal

    def take(self) -> Trial | None:
        """Empty the slot: the running trial, else a cut one not yet collected, else None."""
        with self.lock:
            trial = self.trial or self.cut_trial
            self.trial = None
            self.cut_trial = None
            return trial

    def cut(self, trial: Trial, reason: str) -> None:
        """A fault or e-stop ends ``trial``: keep it for ``take``, tell the listeners.

        Called from the loop thread; a listener must return at once, and a failing one latches
        a ``listener_error`` instead of stopping the loop.
        """
        with self.lock:
            if self.trial is not trial:
                return
            trial.cut_reason = reason
            self.trial = None
            self.cut_trial = trial
        for listener in self.listeners:
            try:
                listener(reason)
            except Exception as error:
                self.latch(f"listener_error: {type(error).__name__}: {error}")
