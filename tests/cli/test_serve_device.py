"""``crepitus serve`` checks the device before serving: a wrong port or a profile that
disagrees with the firmware's handshake is one clear line and exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _serve(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--port", "0", "--data",
         str(tmp_path / "data"), *args],
        capture_output=True, text=True, timeout=120,
    )


def test_profile_mismatch_with_the_firmware_names_the_field(tmp_path: Path) -> None:
    with subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "emulate"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    ) as emulator:
        try:
            assert emulator.stdout is not None
            line = emulator.stdout.readline()
            port = next(word for word in line.split() if word.startswith("/dev/"))
            profile = tmp_path / "other_dummy.toml"
            text = (REPO / "profiles" / "re35_dummy.toml").read_text()
            profile.write_text(text.replace("counts_per_rev = 2000", "counts_per_rev = 4096"))
            result = _serve(tmp_path, "--device", f"serial:{port}", "--profile", str(profile))
        finally:
            emulator.terminate()
            emulator.wait(timeout=30)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "counts_per_rev" in result.stderr
    assert "4096" in result.stderr and "2000" in result.stderr
    assert "Traceback" not in result.stderr
    assert "experimenter console" not in result.stdout  # it never started serving


def test_missing_serial_port_is_one_line(tmp_path: Path) -> None:
    result = _serve(tmp_path, "--device", "serial:/dev/does-not-exist")
    assert result.returncode == 2
    assert "device serial:/dev/does-not-exist" in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
