"""The controller in its own process, for servers whose Python threads would hold the GIL.

:class:`ProcessController` offers the :class:`~backend.control.controller.Controller` interface
but runs the real controller (and its device) in a child process started with ``spawn``. The
parent talks to it over two pipes: requests and replies (start/end trial, e-stop, status), and
an event stream (live batches and fault reasons) read by one receiver thread. CPU-bound threads
in the server process (analysis, JSON encoding) then cannot delay the 1 kHz loop: the child's
GIL serves only the loop, the device reader and two threads that mostly sleep on I/O.

Measured against the in-process thread in ``benchmarks/loop.py`` (docs/control.md).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import queue
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from backend.control.controller import Controller, ControllerError, ControllerStatus
from backend.control.live import LiveFanout, LiveSubscription
from backend.control.settings import ControlSettings
from backend.control.telemetry import TrialRecording
from backend.control.timing import TimingSnapshot
from backend.control.two_interval import TwoIntervalPlan
from backend.hardware.profile import DeviceProfile
from backend.hardware.realtime import make_process_threads_realtime
from backend.model.params import StickSlipParams
from backend.model.render import RenderModel

_REPLY_TIMEOUT_S = 10.0


class ProcessController:
    """A :class:`Controller` running in a child process; same methods, same semantics.

    The live batches the child's loop decimated are republished here by a
    :class:`~backend.control.live.LiveFanout`, the same class the thread controller uses.

    Args:
        device_spec: ``sim``, ``emulator`` or ``serial:PORT`` (built in the child with
            :func:`backend.hardware.open_device`).
        settings: as for :class:`Controller`.
        profile: the device profile; None = the default profile file.
        realtime_helpers: also run the child's other threads (serial reader, an in-process
            emulator, the event forwarder, the request server) at the loop's SCHED_FIFO
            priority, so none of them can be preempted by other processes while it holds the
            child's GIL (which stalled the loop and the reader for 15–20 ms under load: see
            docs/control.md). Only with ``settings.realtime_priority`` set.

    Thread-safe. Fault listeners are called from the parent's receiver thread.
    """

    def __init__(
        self,
        device_spec: str,
        settings: ControlSettings | None = None,
        profile: DeviceProfile | None = None,
        realtime_helpers: bool = True,
    ) -> None:
        self.device_spec = device_spec
        self.realtime_helpers = realtime_helpers
        # The ControlSettings default switch interval (0.1 ms) costs nothing in the child,
        # which holds only the loop, the serial reader and two idle pipe threads.
        self.settings = settings if settings is not None else ControlSettings()
        self.profile = profile
        self._process: multiprocessing.process.BaseProcess | None = None
        self._rpc: Connection | None = None
        self._events: Connection | None = None
        self._lock = threading.Lock()
        self._fanout = LiveFanout()
        self._listeners: tuple[Callable[[str], None], ...] = ()
        self._receiver: threading.Thread | None = None
        #: True if the child's loop thread was granted SCHED_FIFO.
        self.realtime = False

    def start(self) -> None:
        context = multiprocessing.get_context("spawn")
        parent_rpc, child_rpc = context.Pipe()
        events_in, events_out = context.Pipe(duplex=False)
        process = context.Process(
            target=_child_main,
            args=(
                self.device_spec,
                self.settings,
                self.profile,
                self.realtime_helpers,
                child_rpc,
                events_out,
            ),
            name="crepitus-control",
            daemon=True,
        )
        process.start()
        child_rpc.close()
        events_out.close()
        self._process, self._rpc, self._events = process, parent_rpc, events_in
        ok, value = self._receive_reply()
        if not ok:
            process.join(timeout=2.0)
            self._process = None
            raise ControllerError(str(value))
        self.realtime = bool(value)
        self._receiver = threading.Thread(
            target=self._receive_events, name="control-events", daemon=True
        )
        self._receiver.start()

    def _receive_reply(self) -> tuple[bool, Any]:
        rpc = self._rpc
        if rpc is None:
            raise ControllerError("controller process is not running; start it first")
        if not rpc.poll(_REPLY_TIMEOUT_S):
            raise ControllerError(f"controller process did not answer in {_REPLY_TIMEOUT_S} s")
        try:
            reply: tuple[bool, Any] = rpc.recv()
        except EOFError:
            raise ControllerError("controller process ended") from None
        return reply

    def _call(self, name: str, *args: object) -> Any:
        with self._lock:
            rpc = self._rpc
            if rpc is None:
                raise ControllerError("controller process is not running; start it first")
            try:
                rpc.send((name, args))
            except (BrokenPipeError, OSError):
                raise ControllerError("controller process ended") from None
            ok, value = self._receive_reply()
        if not ok:
            raise ControllerError(str(value))
        return value

    def _receive_events(self) -> None:
        events = self._events
        assert events is not None
        while True:
            try:
                kind, payload = events.recv()
            except (EOFError, OSError, TypeError):
                # TypeError: ``stop`` closed the connection while this thread was in recv
                # (multiprocessing then reads from a handle that is None).
                return
            if kind == "live":
                self._fanout.publish(payload)
            elif kind == "fault":
                for listener in self._listeners:
                    try:
                        listener(payload)
                    except Exception:  # a listener bug must not stop the event stream
                        continue

    def stop(self) -> None:
        if self._process is None:
            return
        with contextlib.suppress(ControllerError):
            self._call("stop")
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
        with self._lock:
            for connection in (self._rpc, self._events):
                if connection is not None:
                    connection.close()
            self._rpc = self._events = None
            self._process = None
        if self._receiver is not None:
            self._receiver.join(timeout=2.0)
        self._fanout.close_all()

    def start_trial(
        self, model: RenderModel | StickSlipParams | TwoIntervalPlan, trial_key: str
    ) -> None:
        self._call("start_trial", model, trial_key)

    def end_trial(self) -> TrialRecording:
        recording: TrialRecording = self._call("end_trial")
        return recording

    def estop(self) -> None:
        self._call("estop")

    def clear_estop(self) -> None:
        self._call("clear_estop")

    def clear_faults(self) -> None:
        self._call("clear_faults")

    def status(self) -> ControllerStatus:
        status: ControllerStatus = self._call("status")
        return status

    def timing_snapshot(self) -> TimingSnapshot:
        """Timing statistics of the child's loop (includes p99.9)."""
        snapshot: TimingSnapshot = self._call("timing")
        return snapshot

    def subscribe(self, max_batches: int = 64) -> LiveSubscription:
        return self._fanout.subscribe(max_batches)

    def add_fault_listener(self, callback: Callable[[str], None]) -> None:
        with self._lock:
            self._listeners = (*self._listeners, callback)

    def __enter__(self) -> ProcessController:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()


def _child_main(
    device_spec: str,
    settings: ControlSettings,
    profile: DeviceProfile | None,
    realtime_helpers: bool,
    rpc: Connection,
    events: Connection,
) -> None:
    """The child process: the real controller, a request server and an event forwarder."""
    from backend.hardware import open_device

    try:
        controller = Controller(open_device(device_spec, profile), settings)
        controller.start()
    except (ControllerError, ValueError, OSError) as error:
        rpc.send((False, str(error)))
        return
    rpc.send((True, controller.realtime))
    faults: queue.SimpleQueue[str] = queue.SimpleQueue()
    controller.add_fault_listener(faults.put)  # returns at once: the forwarder sends
    done = threading.Event()
    forwarder = threading.Thread(
        target=_forward_events,
        args=(controller, faults, events, done),
        name="control-forwarder",
        daemon=True,
    )
    forwarder.start()
    if realtime_helpers and settings.realtime_priority is not None:
        make_process_threads_realtime(settings.realtime_priority)
    handlers: dict[str, Callable[..., Any]] = {
        "start_trial": controller.start_trial,
        "end_trial": controller.end_trial,
        "estop": controller.estop,
        "clear_estop": controller.clear_estop,
        "clear_faults": controller.clear_faults,
        "status": controller.status,
        "timing": controller.timing_snapshot,
    }
    try:
        while True:
            try:
                name, args = rpc.recv()
            except (EOFError, OSError):
                break  # the parent is gone: stop safely
            if name == "stop":
                break
            try:
                rpc.send((True, handlers[name](*args)))
            except ControllerError as error:
                rpc.send((False, str(error)))
    finally:
        done.set()
        controller.stop()
        forwarder.join(timeout=1.0)
        with contextlib.suppress(BrokenPipeError, OSError):
            rpc.send((True, None))
        events.close()


def _forward_events(
    controller: Controller,
    faults: queue.SimpleQueue[str],
    events: Connection,
    done: threading.Event,
) -> None:
    """Child thread: send fault reasons and the loop's live batches to the parent."""
    subscription = controller.subscribe(max_batches=64)
    while not done.is_set():
        batch = subscription.poll(0.01)
        try:
            while True:
                events.send(("fault", faults.get_nowait()))
        except queue.Empty:
            pass
        except (BrokenPipeError, OSError):
            return
        if batch:
            try:
                events.send(("live", tuple(batch)))
            except (BrokenPipeError, OSError):
                return


__all__ = ["ProcessController"]
