"""Builds the firmware once per session (``make -C firmware``): host library, ELFs, fuzzer."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from backend.hardware.firmware_core import FIRMWARE_DIR


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    """``firmware/build`` after ``make -C firmware all fuzz`` (fails the test on a build error)."""
    result = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE_DIR), "all", "fuzz"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return FIRMWARE_DIR / "build"
