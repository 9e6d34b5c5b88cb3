"""Tests sleep only where real time is their subject (issue 10): every ``time.sleep`` in
``tests/`` is in a test (or a module) marked ``realtime``, or in one of the few helpers that
wait for something on the real clock (a server, a pty, a stalled host thread)."""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent

#: Helpers that wait on the real clock, with who calls them.
REAL_CLOCK_HELPERS = {
    "utils/waiting.py": "wait_for: servers, ptys, child processes",
    "utils/server.py": "the real uvicorn server's readiness poll",
    "control/devices.py": "StallingEmulatedDevice: the host stall of test_host_stall (realtime)",
}


def _is_realtime_mark(node: ast.expr) -> bool:
    return "realtime" in ast.unparse(node)


def unmarked_sleeps(source: str, where: str) -> list[str]:
    """``where:line`` of each ``time.sleep`` call in ``source`` outside a realtime test."""
    tree = ast.parse(source)
    module_marked = any(
        isinstance(node, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets)
        and _is_realtime_mark(node.value)
        for node in tree.body
    )
    if module_marked:
        return []
    found = []
    for top in tree.body:
        marked = isinstance(top, ast.FunctionDef | ast.AsyncFunctionDef) and any(
            _is_realtime_mark(decorator) for decorator in top.decorator_list
        )
        for node in ast.walk(top):
            if (
                isinstance(node, ast.Call)
                and ast.unparse(node.func) == "time.sleep"
                and not marked
            ):
                found.append(f"{where}:{node.lineno}")
    return found


def test_every_sleep_in_the_tests_is_in_a_realtime_test_or_a_real_clock_helper() -> None:
    found = []
    for path in sorted(TESTS.rglob("*.py")):
        where = path.relative_to(TESTS).as_posix()
        if where not in REAL_CLOCK_HELPERS:
            found += unmarked_sleeps(path.read_text(encoding="utf-8"), where)
    assert found == [], (
        "time.sleep outside a test marked realtime: step a VirtualClock instead, or mark the "
        f"test realtime if real time is its subject: {found}"
    )


def test_the_scan_finds_an_unmarked_sleep_and_accepts_marked_ones() -> None:
    unmarked = "import time\n\ndef test_a() -> None:\n    time.sleep(0.1)\n"
    assert unmarked_sleeps(unmarked, "t.py") == ["t.py:4"]
    marked = (
        "import time\nimport pytest\n\n@pytest.mark.realtime\n"
        "def test_a() -> None:\n    time.sleep(0.1)\n"
    )
    assert unmarked_sleeps(marked, "t.py") == []
    module = "import time\nimport pytest\npytestmark = [pytest.mark.realtime]\n" + unmarked
    assert unmarked_sleeps(module, "t.py") == []
