import os
import threading

import pytest

from backend.hardware.realtime import make_current_thread_realtime, realtime_section


def test_priority_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="1–99"):
        make_current_thread_realtime(0)


def test_section_restores_the_previous_policy() -> None:
    before = os.sched_getscheduler(0)
    with realtime_section(10) as granted:
        if granted:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
    assert os.sched_getscheduler(0) == before


def test_only_the_calling_thread_changes() -> None:
    result: list[bool] = []
    thread = threading.Thread(target=lambda: result.append(make_current_thread_realtime(10)))
    thread.start()
    thread.join()
    assert os.sched_getscheduler(0) != os.SCHED_FIFO or not result[0]
