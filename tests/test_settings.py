from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from backend.settings import Settings, is_loopback


def test_defaults_are_the_simulated_dummy_on_loopback(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path)
    assert settings.device == "sim"
    assert settings.host == "127.0.0.1"
    assert settings.port == 8000
    assert settings.trial_seconds is None  # the experiment's own length
    assert not settings.auth_required


def test_environment_variables_are_read(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CREPITUS_TRIAL_SECONDS", "2.5")
    monkeypatch.setenv("CREPITUS_DEVICE", "serial:/dev/ttyACM0")
    settings = Settings(data_dir=tmp_path)
    assert settings.trial_seconds == 2.5
    assert settings.device == "serial:/dev/ttyACM0"


@pytest.mark.parametrize(
    ("field", "value"),
    [("device", "usb"), ("device", "serial:"), ("trial_seconds", 0), ("port", 65536)],
)
def test_bad_values_name_the_field(tmp_path: Path, field: str, value: object) -> None:
    with pytest.raises(ValidationError) as caught:
        Settings(data_dir=tmp_path, **{field: value})
    assert field in str(caught.value)


def test_loopback_detection() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20")
