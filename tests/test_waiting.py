"""tests/utils/waiting.py's :func:`soon`: it gives a Playwright-style assertion short attempts
until one passes, and fails with the last attempt's own error once its timeout is spent.

The assertions here are stand-ins that spend the time they are given on a fake clock (no browser,
no sleep): an attempt that fails has waited its whole timeout, as Playwright's would.
"""

from __future__ import annotations

import pytest

from tests.utils import waiting
from tests.utils.waiting import SOON_SLICE_MS, soon


class FakeClock:
    """``time.monotonic`` for :mod:`tests.utils.waiting`, advanced by the stand-in assertions."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def monotonic(self) -> float:
        return self.now_s


class Becomes:
    """An assertion that fails (after waiting its timeout) until ``true_at_s`` on the clock; on
    the attempt during which it comes true it passes at once, as ``expect`` does."""

    def __init__(self, clock: FakeClock, true_at_s: float) -> None:
        self.clock = clock
        self.true_at_s = true_at_s
        self.calls: list[tuple[tuple[object, ...], float]] = []

    def __call__(self, *args: object, timeout: float) -> None:
        self.calls.append((args, timeout))
        if self.clock.now_s + timeout / 1000.0 >= self.true_at_s:
            self.clock.now_s = max(self.clock.now_s, self.true_at_s)
            return
        self.clock.now_s += timeout / 1000.0
        raise AssertionError(f"attempt {len(self.calls)}: not yet")


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(waiting.time, "monotonic", fake.monotonic)
    return fake


def test_soon_returns_in_the_attempt_where_it_came_true(clock: FakeClock) -> None:
    start = clock.now_s
    check = Becomes(clock, true_at_s=start + 0.6)
    soon(check, "Trial 1: rated 2.00", timeout=15_000)
    assert clock.now_s == pytest.approx(start + 0.6)
    assert [args for args, _ in check.calls] == [("Trial 1: rated 2.00",)] * 3
    assert {timeout for _, timeout in check.calls} == {SOON_SLICE_MS}


def test_soon_raises_the_last_attempts_failure_when_its_timeout_is_spent(
    clock: FakeClock,
) -> None:
    start = clock.now_s
    check = Becomes(clock, true_at_s=start + 60.0)
    with pytest.raises(AssertionError, match="attempt 20: not yet"):  # 20 × 250 ms
        soon(check, timeout=5_000)
    assert clock.now_s == pytest.approx(start + 5.0)  # the whole timeout, not more
    assert sum(timeout for _, timeout in check.calls) == pytest.approx(5_000)
    assert all(timeout <= SOON_SLICE_MS for _, timeout in check.calls)


def test_soon_passes_any_other_error_on_at_once(clock: FakeClock) -> None:
    calls: list[float] = []

    def broken(*, timeout: float) -> None:
        calls.append(timeout)
        raise RuntimeError("strict mode violation: 2 elements")

    with pytest.raises(RuntimeError, match="strict mode"):
        soon(broken)
    assert calls == [SOON_SLICE_MS]
