"""The suite's two phases (tests/conftest.py, scripts/test.sh) partition it: every collected test
is in exactly one phase, neither phase is empty, and scripts/test.sh runs each phase once (with
PYTEST_WORKERS set) or the whole suite in one run (the default)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from tests.conftest import COUNTS, PHASES, phase_counts

TEST_SH = Path(__file__).resolve().parents[1] / "scripts" / "test.sh"


class _Item:
    """The one thing a phase reads of a test: its markers."""

    def __init__(self, nodeid: str, *markers: str) -> None:
        self.nodeid = nodeid
        self.markers = markers

    def get_closest_marker(self, name: str) -> object | None:
        return name if name in self.markers else None


def _items(*tests: tuple[str, ...]) -> list[pytest.Item]:
    return [_Item(f"t.py::test_{i}", *markers) for i, markers in enumerate(tests)]  # type: ignore[misc]


def test_each_test_is_in_one_phase_by_its_markers() -> None:
    items = _items((), ("slow",), ("realtime",), ("e2e",), ("e2e", "realtime"), ("slow", "e2e"))
    assert phase_counts(items) == {"parallel": 2, "serial": 4}
    assert [name for item in items for name, member in PHASES.items() if member(item)] == [
        "parallel", "parallel", "serial", "serial", "serial", "serial",
    ]  # fmt: skip


def test_a_test_in_no_phase_or_in_two_is_refused_by_name() -> None:
    overlapping = {"parallel": lambda item: True, "serial": lambda item: True}
    with pytest.raises(pytest.UsageError, match=r"t.py::test_0 is in the phases \['parallel'"):
        phase_counts(_items(()), overlapping)
    gap = {"parallel": lambda item: False, "serial": lambda item: False}
    with pytest.raises(pytest.UsageError, match=r"t.py::test_0 is in the phases \[\]"):
        phase_counts(_items(()), gap)


def test_this_runs_collection_was_split_and_its_phase_runs_all_of_its_tests(
    request: pytest.FixtureRequest,
) -> None:
    """The collection hook (tests/conftest.py) counted every collected test in one phase; the
    phase of this run (if any) kept all of its own and nothing else, unless -k or -m chose."""
    counts = request.config.stash[COUNTS]
    selected = len(request.session.items)
    phase = request.config.getoption("--phase")
    chosen = request.config.getoption("keyword") or request.config.getoption("markexpr")
    if not chosen:
        assert selected == (counts[phase] if phase else sum(counts.values())), counts
    assert sum(counts.values()) >= selected > 0


def test_the_script_runs_the_whole_suite_once_or_each_phase_once() -> None:
    script = TEST_SH.read_text(encoding="utf-8").replace("\\\n", " ")  # join continued lines
    runs = [
        shlex.split(line.split("||")[0])
        for line in script.splitlines()
        if re.search(r"-m pytest\b", line) and not line.lstrip().startswith("#")
    ]
    phases = [run[run.index("--phase") + 1] for run in runs if "--phase" in run]
    assert len(runs) == 3 and len(phases) == 2, runs  # one whole run, or the two phases
    assert sorted(phases) == sorted(PHASES)
    options = [run[run.index("pytest") + 1 :] for run in runs]
    assert all("-m" not in given for given in options), "a -m would drop tests from a phase"
    parallel = next(run for run in runs if "parallel" in run)
    assert "-n" in parallel
