"""Running ``crepitus`` subcommands as a user does: a child process, its output captured."""

from __future__ import annotations

import subprocess
import sys


def run_serve(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    """``python -m backend.cli serve ARGS…`` to completion (for flags it refuses at once)."""
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
