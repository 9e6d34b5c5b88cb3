"""The frontend's API types (``frontend/src/api-schema.d.ts``) match the server's schema."""

from __future__ import annotations

import difflib
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "gen_api.py"
CHECKED_IN = REPO / "frontend" / "src" / "api-schema.d.ts"
GENERATOR = REPO / "frontend" / "node_modules" / ".bin" / "openapi-typescript"


def test_checked_in_api_types_are_what_the_server_schema_generates(tmp_path: Path) -> None:
    assert GENERATOR.is_file(), "openapi-typescript missing: run cd frontend && npm ci"
    fresh = tmp_path / "api-schema.d.ts"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(fresh)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    want = fresh.read_text(encoding="utf-8")
    have = CHECKED_IN.read_text(encoding="utf-8")
    diff = "".join(
        difflib.unified_diff(
            have.splitlines(keepends=True),
            want.splitlines(keepends=True),
            "checked in",
            "from app.openapi()",
            n=1,
        )
    )
    assert want == have, (
        "frontend/src/api-schema.d.ts is stale; regenerate it with "
        f"`cd frontend && npm run gen:api`:\n{diff[:4000]}"
    )
