import time

import pytest

from backend.control.scheduler import DeadlineScheduler, SamplePhaseLock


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


def test_shift_moves_the_next_deadline() -> None:
    scheduler = DeadlineScheduler(0.001)
    scheduler.start()
    scheduler.shift(0.01)
    start = time.monotonic()
    scheduler.wait()
    assert time.monotonic() - start >= 0.009


def test_phase_error_wraps_to_the_shortest_way() -> None:
    lock = SamplePhaseLock(0.001, target_s=0.0002, gain=0.1)
    assert lock.error(0.0002) == pytest.approx(0.0)
    assert lock.error(0.0004) == pytest.approx(0.0002)  # tick 0.2 ms too late after its sample
    assert lock.error(0.0009) == pytest.approx(-0.0003)  # quicker to wait for the next one
    assert lock.correction(0.0004) == pytest.approx(-0.00002)
    assert lock.correction(0.005) == 0.0  # stale samples do not steer


def test_phase_lock_follows_a_device_clock_that_runs_fast() -> None:
    """Pure simulation: device samples every 0.999 ms, host ticks on a 1 ms grid + the lock."""
    lock = SamplePhaseLock(0.001, target_s=0.00015, gain=0.05)
    device_period = 0.000999
    tick = 0.0005
    ages = []
    for _ in range(3000):
        latest_arrival = (tick // device_period) * device_period
        age = tick - latest_arrival
        ages.append(age)
        tick += 0.001 + lock.correction(age)
    settled = ages[-500:]
    assert max(settled) - min(settled) < 0.00005
    assert sum(settled) / len(settled) == pytest.approx(0.00015, abs=0.00003)


def test_phase_lock_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="gain"):
        SamplePhaseLock(0.001, gain=0.0)
    with pytest.raises(ValueError, match="target_s"):
        SamplePhaseLock(0.001, target_s=0.002)
