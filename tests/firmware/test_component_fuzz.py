"""The render-model loader and step under AddressSanitizer and UBSan (fuzz_components.c)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path


def test_mutated_models_are_refused_or_render_finite_bounded_torque(firmware_build: Path) -> None:
    result = subprocess.run(
        [str(firmware_build / "fuzz" / "fuzz_components"), "100000", "20261213"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "runtime error" not in result.stderr and "AddressSanitizer" not in result.stderr
    report = json.loads(result.stdout)
    assert report["inputs"] == 100_000 and report["out_of_bounds"] == 0
    # Both sides of the checks were reached: many models built and stepped, many refused, and
    # models through the firmware's RENDER_MODEL path accepted too.
    assert 5_000 < report["accepted"] < 95_000
    assert report["steps"] == 200 * report["accepted"]
    assert report["firmware_accepted"] > 500
