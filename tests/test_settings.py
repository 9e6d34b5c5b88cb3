"""The server's settings: defaults, environment, errors naming the field, and the nested control
settings (one ControlSettings, its defaults the only ones; the old flat names still work)."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from backend.control.settings import ControlSettings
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


def test_the_control_defaults_are_the_controllers_own() -> None:
    assert Settings().control == ControlSettings()


def test_flat_names_and_nested_ones_reach_the_controller(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CREPITUS_STALE_SAMPLE_MS", "40")
    monkeypatch.setenv("CREPITUS_CONTROL__RATE_HZ", "500")
    settings = Settings(live_batch=4)
    assert settings.control.stale_sample_ms == 40.0
    assert settings.control.rate_hz == 500.0
    assert settings.control.live_batch == 4
    assert Settings(control=ControlSettings(live_rate_hz=50.0)).control.live_rate_hz == 50.0


def test_a_bad_control_value_names_the_field() -> None:
    with pytest.raises(ValidationError, match=r"ControlSettings\.live_batch must be an integer"):
        Settings(live_batch=0)
    with pytest.raises(ValidationError, match="device must be sim, emulator or serial:PORT"):
        Settings(device="usb")
