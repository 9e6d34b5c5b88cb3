import pytest

from backend.control.settings import ControlSettings


def test_defaults_are_1khz_with_a_short_switch_interval() -> None:
    settings = ControlSettings()
    assert settings.period_s == pytest.approx(0.001)
    assert settings.switch_interval_s == pytest.approx(0.0001)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"rate_hz": 0}, "rate_hz must be finite and > 0"),
        ({"velocity_cutoff_hz": float("nan")}, "velocity_cutoff_hz"),
        ({"live_rate_hz": 2000.0}, "must not exceed rate_hz"),
        ({"live_batch": 0}, "live_batch"),
        ({"joint_min": 1.0, "joint_max": 0.5}, "joint_min"),
        ({"realtime_priority": 120}, "realtime_priority"),
        ({"torque_limit": -1.0}, "torque_limit"),
    ],
)
def test_bad_settings_name_the_field(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ControlSettings(**changes)  # type: ignore[arg-type]
