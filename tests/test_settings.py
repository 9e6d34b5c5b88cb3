"""The server's settings nest the controller's: one ControlSettings, its defaults the only ones,
and the old flat names (keyword and CREPITUS_* environment) still work."""

import pytest
from pydantic import ValidationError

from backend.control.settings import ControlSettings
from backend.settings import Settings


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
