"""Ask the OS for real-time scheduling of the calling thread (Linux ``SCHED_FIFO``).

A 1 kHz loop on a busy machine waits for a CPU behind every other runnable process; a
``SCHED_FIFO`` thread preempts them. It needs CAP_SYS_NICE (root, or an rtprio limit); without
it the call simply reports False and the thread keeps the normal policy. The loops sleep every
period, so a real-time thread cannot starve the machine.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator


def make_current_thread_realtime(priority: int) -> bool:
    """Switch the calling thread to ``SCHED_FIFO`` at ``priority`` (1–99); True if granted."""
    if not 1 <= priority <= 99:
        raise ValueError(f"real-time priority must be 1–99, got {priority!r}")
    setter = getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        return False
    try:
        setter(0, policy, os.sched_param(priority))  # pid 0: the calling thread on Linux
    except (PermissionError, OSError):
        return False
    return True


@contextlib.contextmanager
def realtime_section(priority: int | None) -> Iterator[bool]:
    """Run a block with the calling thread at ``SCHED_FIFO`` ``priority``; restore afterwards.

    Yields whether real-time scheduling was granted. ``None`` leaves the policy alone.
    """
    if priority is None or not hasattr(os, "sched_getscheduler"):
        yield False
        return
    policy = os.sched_getscheduler(0)
    param = os.sched_getparam(0)
    granted = make_current_thread_realtime(priority)
    try:
        yield granted
    finally:
        if granted:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, policy, param)


def make_process_threads_realtime(priority: int) -> int:
    """Switch every running Python thread of this process to ``SCHED_FIFO`` at ``priority``.

    For a process that holds only the control loop and its helpers (the controller process):
    a helper thread preempted by other processes while it holds the GIL would stall the
    real-time threads behind it (priority inversion through the GIL). Returns how many
    threads were switched (0 if not permitted).
    """
    if not 1 <= priority <= 99:
        raise ValueError(f"real-time priority must be 1–99, got {priority!r}")
    setter = getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        return 0
    switched = 0
    for thread in threading.enumerate():
        tid = thread.native_id
        if tid is None:
            continue
        try:
            setter(tid, policy, os.sched_param(priority))
        except (PermissionError, OSError):
            continue
        switched += 1
    return switched
