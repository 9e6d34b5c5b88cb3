"""The frontend's own unit tests (vitest), so that ``make test`` runs them too."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

FRONTEND = Path(__file__).resolve().parents[2] / "frontend"

pytestmark = pytest.mark.e2e


def test_vitest_suite_passes() -> None:
    npx = shutil.which("npx")
    assert npx, "node/npx missing: the frontend build needs Node 20 (see scripts/setup.sh)"
    assert (FRONTEND / "node_modules").is_dir(), "run: cd frontend && npm ci"
    result = subprocess.run(
        [npx, "vitest", "run", "--reporter=dot"],
        cwd=FRONTEND,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "passed" in result.stdout
