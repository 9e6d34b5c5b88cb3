"""The C frame parser and message handling under AddressSanitizer and UBSan, 10⁶ random frames."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path


def test_a_million_random_frames_do_not_crash_or_read_past_a_buffer(firmware_build: Path) -> None:
    result = subprocess.run(
        [str(firmware_build / "fuzz" / "fuzz_frames"), "1000000", "20261213"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "runtime error" not in result.stderr and "AddressSanitizer" not in result.stderr
    report = json.loads(result.stdout)
    assert report["inputs"] == 1_000_000
    assert report["clean"] == report["clean_decoded"] > 100_000
    assert report["crc_errors"] > 0 and report["oversize"] > 0  # the mangling reached the checks
