"""Builds the firmware once per session (``make -C firmware``): host library, ELFs, fuzzer."""

from __future__ import annotations

import fcntl
import subprocess
from pathlib import Path

import pytest

from backend.hardware.firmware_core import FIRMWARE_DIR


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    """``firmware/build`` after ``make -C firmware all fuzz`` (fails the test on a build error).

    Under pytest-xdist each worker asks for it: a lock on ``build/.make.lock`` lets one ``make``
    run at a time, and the next finds everything up to date (two at once would write the same
    object files)."""
    build = FIRMWARE_DIR / "build"
    build.mkdir(exist_ok=True)
    with (build / ".make.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        result = subprocess.run(
            ["make", "-s", "-C", str(FIRMWARE_DIR), "all", "fuzz"],
            capture_output=True,
            text=True,
        )
    assert result.returncode == 0, result.stdout + result.stderr
    return build
