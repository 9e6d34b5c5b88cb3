"""SCHED_FIFO for the calling thread. Whether it is granted depends on the machine (root or
CAP_SYS_NICE); where it is not, the tests that need it skip and say so."""

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from backend.hardware.realtime import make_current_thread_realtime, realtime_section

REPO = Path(__file__).resolve().parents[2]
NOT_GRANTED = "SCHED_FIFO not granted here (needs root or CAP_SYS_NICE / an rtprio limit)"


def test_priority_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="1–99"):
        make_current_thread_realtime(0)


def test_section_switches_and_restores_the_previous_policy() -> None:
    before = os.sched_getscheduler(0)
    with realtime_section(10) as granted:
        if not granted:
            pytest.skip(NOT_GRANTED)
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
    assert os.sched_getscheduler(0) == before


def test_a_refused_section_leaves_the_policy_alone() -> None:
    before = os.sched_getscheduler(0)
    with realtime_section(None) as granted:
        assert granted is False
        assert os.sched_getscheduler(0) == before


def test_only_the_calling_thread_changes() -> None:
    result: list[tuple[bool, int]] = []

    def switch() -> None:
        granted = make_current_thread_realtime(10)
        result.append((granted, os.sched_getscheduler(0)))

    thread = threading.Thread(target=switch)
    thread.start()
    thread.join()
    granted, policy_in_thread = result[0]
    if not granted:
        pytest.skip(NOT_GRANTED)
    assert policy_in_thread == os.SCHED_FIFO
    assert os.sched_getscheduler(0) != os.SCHED_FIFO


def test_every_thread_of_a_process_can_be_made_real_time() -> None:
    # In a child process: switching every thread of the test process would be rude.
    script = (
        "import os, threading, time\n"
        "from backend.hardware.realtime import make_process_threads_realtime\n"
        "done = threading.Event()\n"
        "t = threading.Thread(target=done.wait); t.start()\n"
        "n = make_process_threads_realtime(10)\n"
        "print(n, os.sched_getscheduler(t.native_id) == os.SCHED_FIFO)\n"
        "done.set(); t.join()\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, cwd=REPO
    ).stdout.split()
    if out[0] == "0":
        pytest.skip(NOT_GRANTED)
    assert out == ["2", "True"]
