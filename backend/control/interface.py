"""What the lab server needs of a controller: :class:`ControllerLike`.

Both :class:`~backend.control.controller.Controller` (the loop in a thread of this process) and
:class:`~backend.control.process.ProcessController` (the loop in its own process) meet it, so
the API is typed against this protocol, not a union of the two.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from backend.control.controller import ControllerStatus
    from backend.control.live import LiveSubscription
    from backend.control.telemetry import TrialRecording
    from backend.control.timing import TimingSnapshot
    from backend.control.two_interval import TwoIntervalPlan
    from backend.model.params import StickSlipParams
    from backend.model.render import RenderModel


class ControllerLike(Protocol):
    """A running 1 kHz controller as its callers see it (thread-safe methods)."""

    #: True if the loop thread was granted SCHED_FIFO.
    realtime: bool

    def start(self) -> None:
        """Open the device and start the loop with zero torque."""
        ...

    def stop(self) -> None:
        """Zero the command, stop the loop, close the device. Idempotent."""
        ...

    def start_trial(
        self, model: RenderModel | StickSlipParams | TwoIntervalPlan, trial_key: str
    ) -> None:
        """Start rendering ``model`` (StickSlipParams: the crepitus-only model; a
        TwoIntervalPlan: a two-interval trial); raises ControllerError if refused."""
        ...

    def end_trial(self) -> TrialRecording:
        """Torque to zero at once; the trial's recording (or a cut trial's)."""
        ...

    def estop(self) -> None: ...

    def clear_estop(self) -> None: ...

    def clear_faults(self) -> None: ...

    def status(self) -> ControllerStatus: ...

    def timing_snapshot(self) -> TimingSnapshot: ...

    def subscribe(self, max_batches: int = 64) -> LiveSubscription: ...

    def add_fault_listener(self, callback: Callable[[str], None]) -> None: ...
