import time

import pytest

from backend.control.scheduler import DeadlineScheduler


def test_absolute_deadlines_do_not_drift() -> None:
    scheduler = DeadlineScheduler(0.002)
    scheduler.start()
    start = time.monotonic()
    ticks = [scheduler.wait() for _ in range(100)]
    elapsed = time.monotonic() - start
    skipped = sum(t.skipped for t in ticks)
    # 100 ticks (plus any skipped deadlines) of 2 ms: the schedule, not the sum of sleeps.
    assert elapsed == pytest.approx((100 + skipped) * 0.002, abs=0.004 + 0.1 * skipped * 0.002)
    assert all(t.lateness >= 0 for t in ticks)


def test_a_long_stall_skips_deadlines_instead_of_bursting() -> None:
    scheduler = DeadlineScheduler(0.001)
    scheduler.start()
    scheduler.wait()
    time.sleep(0.02)
    late = scheduler.wait()
    assert late.skipped >= 15
    following = scheduler.wait()
    assert following.lateness < 0.02  # back on the grid, not 20 ticks in a burst


def test_spin_mode_wakes_close_to_the_deadline() -> None:
    scheduler = DeadlineScheduler(0.001, spin_s=0.0002)
    scheduler.start()
    ticks = [scheduler.wait() for _ in range(20)]
    assert all(t.lateness >= 0 for t in ticks)


def test_bad_period_is_refused() -> None:
    with pytest.raises(ValueError, match="period_s must be > 0"):
        DeadlineScheduler(0.0)
