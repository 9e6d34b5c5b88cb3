"""The polling helpers of the suite, for tests whose subject runs on the real clock (a server, a
pty, a child process, a browser). Tests of the control loop step a virtual clock instead."""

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


#: How long one attempt of :func:`soon` lets a Playwright assertion wait [ms]. Playwright's own
#: waits (``expect``, an action's auto-wait) re-check after 0, 20, 50, 100 and 100 ms and then
#: only every 500 ms, leaving out the steps longer than a fifth of their timeout; a wait on a
#: screen's 300 ms poll thus often learns of the change up to half a second late. An attempt of
#: 250 ms keeps the steps of at most 50 ms.
SOON_SLICE_MS = 250.0


def soon(assertion: Callable[..., None], *args: object, timeout: float = 15_000) -> None:
    """Run the Playwright assertion ``assertion(*args, timeout=...)`` until it passes, checking
    about every 50 ms for up to ``timeout`` ms (:data:`SOON_SLICE_MS`); the last attempt's
    failure is raised as it is, so the message is Playwright's.

    ``soon(expect(page.locator("#rating")).to_be_visible)`` is the same test as
    ``expect(...).to_be_visible(timeout=15_000)``, only noticing sooner when it comes true.
    """
    deadline = time.monotonic() + timeout / 1000.0
    while True:
        left_ms = (deadline - time.monotonic()) * 1000.0
        if left_ms <= SOON_SLICE_MS:
            assertion(*args, timeout=max(left_ms, 1.0))
            return
        try:
            assertion(*args, timeout=SOON_SLICE_MS)
            return
        except AssertionError:
            continue
