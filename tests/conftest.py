"""The suite's two phases (``PYTEST_WORKERS=2 scripts/test.sh``): ``--phase parallel`` runs the
tests whose subject is not real time, spread over pytest-xdist workers; ``--phase serial`` runs
the real-time and browser tests (marked ``realtime`` or ``e2e``) one at a time, so that no other
test starves their clocks.

Each phase is a predicate on a test's markers, and every run checks on its whole collection that
each test belongs to exactly one phase (:func:`phase_counts`): together the two phases run the
suite, each test once. A phase that selects no test fails the run (pytest's exit status 5).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest

#: Markers whose tests run in the serial phase: real time is their subject, or they drive a real
#: browser against a real server on the wall clock.
SERIAL_MARKERS = ("realtime", "e2e")


def is_serial(item: pytest.Item) -> bool:
    """True for a test marked ``realtime`` or ``e2e`` (on it, its class or its module)."""
    return any(item.get_closest_marker(name) is not None for name in SERIAL_MARKERS)


#: The phases, by name: which tests each one runs.
PHASES: dict[str, Callable[[pytest.Item], bool]] = {
    "parallel": lambda item: not is_serial(item),
    "serial": is_serial,
}


def phase_counts(
    items: Sequence[pytest.Item],
    phases: dict[str, Callable[[pytest.Item], bool]] = PHASES,
) -> dict[str, int]:
    """The number of tests of each phase; raises :class:`pytest.UsageError` naming a test that
    no phase or more than one phase runs."""
    counts = dict.fromkeys(phases, 0)
    for item in items:
        claimed = [name for name, member in phases.items() if member(item)]
        if len(claimed) != 1:
            raise pytest.UsageError(
                f"{item.nodeid} is in the phases {claimed}; every test must be in exactly one "
                f"of {list(phases)} (tests/conftest.py)"
            )
        counts[claimed[0]] += 1
    return counts


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--phase",
        choices=sorted(PHASES),
        default=None,
        help="run one phase of scripts/test.sh: parallel (not realtime, not e2e; meant for "
        "-n 2) or serial (realtime or e2e); default: every test",
    )


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    counts = phase_counts(items)
    config.stash[COUNTS] = counts
    phase = config.getoption("--phase")
    if phase is None:
        return
    member = PHASES[phase]
    kept = [item for item in items if member(item)]
    left = [item for item in items if not member(item)]
    if left:
        config.hook.pytest_deselected(items=left)
    items[:] = kept
    config.stash[_SUMMARY] = (
        f"phase {phase}: {counts[phase]} of {len(left) + len(kept)} collected tests "
        + ", ".join(f"{name} {n}" for name, n in counts.items())
    )


_SUMMARY = pytest.StashKey[str]()
#: The number of collected tests of each phase (before any selection), for tests/test_phases.py.
COUNTS = pytest.StashKey[dict[str, int]]()


def pytest_report_collectionfinish(config: pytest.Config) -> str | None:
    return config.stash.get(_SUMMARY, None)
