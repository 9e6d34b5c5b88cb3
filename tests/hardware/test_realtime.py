"""SCHED_FIFO for the calling thread. Whether it is granted depends on the machine (root or
CAP_SYS_NICE); where it is not, the tests that need it skip and say so."""

import os
import threading

import pytest

from backend.hardware.realtime import make_current_thread_realtime, realtime_section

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
