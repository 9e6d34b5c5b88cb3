"""Size limits of issue 10: no module in ``backend/`` over 400 lines and no function over 60,
except the stick-slip step and the files named below with the owner who will split them."""

from __future__ import annotations

import ast
from pathlib import Path

BACKEND = Path(__file__).resolve().parents[1] / "backend"
MODULE_LIMIT = 400
FUNCTION_LIMIT = 60

#: The one function allowed to be long: the stick-slip step (its cases read best together).
LONG_FUNCTIONS_ALLOWED = {"model/stick_slip.py::_advance"}

#: Files not yet split, each with who will split it. Remove an entry once its file is split.
ALLOWED_FILES: dict[str, str] = {}


def oversized(source: str, where: str) -> list[str]:
    """The module (over MODULE_LIMIT lines) and functions (over FUNCTION_LIMIT lines, by
    their first to last line) of ``source``, named ``where::name (N lines)``."""
    found = []
    lines = len(source.splitlines())
    if lines > MODULE_LIMIT:
        found.append(f"{where} ({lines} lines)")
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > FUNCTION_LIMIT:
                found.append(f"{where}::{node.name} ({length} lines)")
    return found


def test_no_module_or_function_in_backend_is_over_the_limits() -> None:
    found = []
    for path in sorted(BACKEND.rglob("*.py")):
        where = path.relative_to(BACKEND).as_posix()
        if where in ALLOWED_FILES:
            continue
        found += [
            item
            for item in oversized(path.read_text(encoding="utf-8"), where)
            if item.split(" (")[0] not in LONG_FUNCTIONS_ALLOWED
        ]
    assert found == [], (
        f"over {MODULE_LIMIT} lines per module or {FUNCTION_LIMIT} per function: split them "
        f"along their concepts: {found}"
    )


def test_the_scan_finds_a_long_function_and_a_long_module() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(FUNCTION_LIMIT))
    source = f"def long_one() -> None:\n{body}\n\nasync def short() -> None:\n    pass\n"
    assert oversized(source, "m.py") == [f"m.py::long_one ({FUNCTION_LIMIT + 1} lines)"]
    method = "class C:\n    def m(self) -> None:\n" + "".join(
        f"        y{i} = {i}\n" for i in range(FUNCTION_LIMIT)
    )
    assert oversized(method, "c.py") == [f"c.py::m ({FUNCTION_LIMIT + 1} lines)"]
    padding = "\n".join(f"z{i} = {i}" for i in range(MODULE_LIMIT + 1))
    assert oversized(padding, "big.py") == [f"big.py ({MODULE_LIMIT + 1} lines)"]


def test_the_allowed_files_exist() -> None:
    missing = [name for name in ALLOWED_FILES if not (BACKEND / name).is_file()]
    assert missing == [], f"allow-listed files that no longer exist: {missing}"
