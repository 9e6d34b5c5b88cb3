"""The host library is rebuilt when a C source it is built from is newer than it, so a checkout
whose C changed since the last build never loads the old library."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from backend.hardware import firmware_lib


@pytest.fixture
def tree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A firmware folder with the real sources' layout and a library built after them."""
    firmware = tmp_path / "firmware"
    for folder in ("core", "ports/host"):
        (firmware / folder).mkdir(parents=True)
        (firmware / folder / "x.c").write_text("int x;\n", encoding="utf-8")
    (firmware / "Makefile").write_text("host:\n", encoding="utf-8")
    built = firmware / "build" / "host" / "libcrepitus_fw.so"
    built.parent.mkdir(parents=True)
    shutil.copy(firmware_lib.library()._name, built)  # the real library, as a file
    for path in firmware.rglob("*"):
        if path.is_file() and path != built:
            os.utime(path, (1_000_000, 1_000_000))
    os.utime(built, (2_000_000, 2_000_000))
    monkeypatch.setattr(firmware_lib, "FIRMWARE_DIR", firmware)
    monkeypatch.setattr(firmware_lib, "LIBRARY_PATH", built)
    return firmware


def test_a_library_newer_than_its_sources_is_up_to_date(tree: Path) -> None:
    assert not firmware_lib._out_of_date()


@pytest.mark.parametrize("source", ["core/x.c", "ports/host/x.c", "Makefile"])
def test_a_source_newer_than_the_library_makes_it_out_of_date(tree: Path, source: str) -> None:
    os.utime(tree / source, (3_000_000, 3_000_000))
    assert firmware_lib._out_of_date()


def test_a_missing_library_is_out_of_date(tree: Path) -> None:
    (tree / "build" / "host" / "libcrepitus_fw.so").unlink()
    assert firmware_lib._out_of_date()
