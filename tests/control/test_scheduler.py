"""The deadline scheduler on a virtual clock (exact), and its spin phase on a scripted clock."""

import pytest

from backend.clock import VirtualClock
from backend.control.scheduler import DeadlineScheduler, SamplePhaseLock


class SlowSleeper(VirtualClock):
    """Sleeps ``extra_ns`` past each deadline, as a loaded machine does."""

    def __init__(self, extra_ns: int) -> None:
        super().__init__()
        self.extra_ns = extra_ns

    def sleep_until(self, deadline_ns: int) -> None:
        super().sleep_until(deadline_ns + self.extra_ns)


class PollingClock(VirtualClock):
    """A clock whose sleep wakes ``early_ns`` early and that moves ``poll_ns`` per reading (a
    busy-wait on it takes time), recording what the scheduler asked to sleep until."""

    def __init__(self, early_ns: int, poll_ns: int) -> None:
        super().__init__()
        self.early_ns = early_ns
        self.poll_ns = poll_ns
        self.asked: list[int] = []

    def monotonic_ns(self) -> int:
        self._now_ns += self.poll_ns
        return self._now_ns

    def sleep_until(self, deadline_ns: int) -> None:
        self.asked.append(deadline_ns)
        super().sleep_until(deadline_ns - self.early_ns)


def test_absolute_deadlines_do_not_drift() -> None:
    clock = SlowSleeper(extra_ns=300_000)  # every wake-up 0.3 ms late
    scheduler = DeadlineScheduler(0.002, clock=clock)
    scheduler.start()
    start = clock.monotonic_ns()
    ticks = [scheduler.wait() for _ in range(100)]
    # 100 ticks of 2 ms: the schedule, not the sum of late sleeps (which would be 230 ms).
    assert clock.monotonic_ns() - start == 100 * 2_000_000 + 300_000
    assert all(t.lateness == pytest.approx(0.0003) and t.skipped == 0 for t in ticks)


def test_a_long_stall_skips_deadlines_instead_of_bursting() -> None:
    clock = VirtualClock()
    scheduler = DeadlineScheduler(0.001, clock=clock)
    scheduler.start()
    scheduler.wait()
    clock.advance(0.0205)
    late = scheduler.wait()
    assert late.skipped == 19 and late.lateness == pytest.approx(0.0195)
    following = scheduler.wait()
    assert following.lateness == 0.0  # back on the grid, not 20 ticks in a burst
    assert following.now - late.now == pytest.approx(0.0005)


def test_spin_mode_sleeps_short_of_the_deadline_then_spins_onto_it() -> None:
    # The sleep wakes 0.15 ms early (within the 0.2 ms spin); each clock reading takes 5 µs.
    clock = PollingClock(early_ns=150_000, poll_ns=5_000)
    scheduler = DeadlineScheduler(0.001, spin_s=0.0002, clock=clock)
    scheduler.start()
    deadlines = []
    ticks = []
    for _ in range(20):
        deadlines.append(scheduler._next_ns)
        ticks.append(scheduler.wait())
    # It asked to sleep until 0.2 ms before each deadline, and woke within one poll after it.
    assert clock.asked == [d - 200_000 for d in deadlines]
    assert all(0.0 <= t.lateness <= 10e-6 for t in ticks)


def test_without_spin_a_late_sleep_is_reported_as_lateness() -> None:
    scheduler = DeadlineScheduler(0.001, clock=SlowSleeper(extra_ns=400_000))
    scheduler.start()
    assert scheduler.wait().lateness == pytest.approx(0.0004)


def test_bad_period_is_refused() -> None:
    with pytest.raises(ValueError, match="period_s must be > 0"):
        DeadlineScheduler(0.0)


def test_shift_moves_the_next_deadline() -> None:
    clock = VirtualClock()
    scheduler = DeadlineScheduler(0.001, clock=clock)
    scheduler.start()
    start = clock.monotonic_ns()
    scheduler.shift(0.01)
    tick = scheduler.wait()
    assert clock.monotonic_ns() - start == 11_000_000 and tick.lateness == 0.0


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
