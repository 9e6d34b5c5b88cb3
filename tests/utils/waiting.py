"""The one polling helper of the suite, for tests whose subject runs on the real clock (a
server, a pty, a child process). Tests of the control loop step a virtual clock instead."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(condition: Callable[[], bool], timeout_s: float = 3.0, poll_s: float = 0.002) -> bool:
    """Poll ``condition`` until it is true or ``timeout_s`` passed; returns its last value.

    Use as ``assert wait_for(lambda: ...)``: the test fails if it never came true.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(poll_s)
    return condition()
