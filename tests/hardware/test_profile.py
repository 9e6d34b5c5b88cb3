from pathlib import Path

import pytest

from backend.hardware.device import DeviceInfo
from backend.hardware.profile import (
    DEFAULT_PROFILE_PATH,
    ProfileError,
    check_handshake,
    dump_profile,
    load_profile,
    parse_profile,
)


def test_default_profile_loads_and_describes_the_paper_dummy() -> None:
    profile = load_profile(DEFAULT_PROFILE_PATH)
    assert profile.gear_ratio == 86.0
    assert profile.gear_friction == pytest.approx(0.2)
    assert profile.watchdog_ms == 20


def test_dump_then_parse_round_trips() -> None:
    profile = load_profile().with_updates(joint_zero=0.0123, gear_friction=0.31)
    assert parse_profile(dump_profile(profile, "calibrated")) == profile


def test_counts_and_angle_conversions_are_inverse() -> None:
    profile = load_profile().with_updates(joint_zero=0.05, encoder_sign=-1)
    for angle in (-0.3, 0.0, 0.7, 2.0):
        assert profile.counts_to_angle(profile.angle_to_counts(angle)) == pytest.approx(
            angle, abs=1e-4
        )


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("gear_ratio = 86.0", "gear_ratio = -1.0", "gear_ratio"),
        ("encoder_sign = 1", "encoder_sign = 2", "encoder_sign = 2: must be \\+1 or -1"),
        ("watchdog_ms = 20", "watchdog_ms = 20.5", "watchdog_ms must be an integer"),
        ("compensation_gain = 0.8", "compensation_gain = 1.5", "compensation_gain"),
        ("joint_min = -0.35", "joint_min = 3.0", "joint_min"),
        ("[friction]", "[friction]\nbogus = 1", "unknown key\\(s\\) bogus"),
        ("gear_friction = 0.2\n", "", "missing key gear_friction"),
        ('device_id = "re35-dummy"', "device_id = 5", "device_id must be a string"),
    ],
)
def test_bad_profiles_name_the_field(old: str, new: str, message: str) -> None:
    text = DEFAULT_PROFILE_PATH.read_text()
    assert old in text
    with pytest.raises(ProfileError, match=message):
        parse_profile(text.replace(old, new), "test.toml")


def test_missing_file_and_bad_toml_are_clear(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match="cannot read profile"):
        load_profile(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[device\n")
    with pytest.raises(ProfileError, match="not valid TOML"):
        load_profile(bad)


def _info(**changes: object) -> DeviceInfo:
    profile = load_profile()
    values: dict[str, object] = {
        "device_id": profile.device_id,
        "firmware_version": "1.0.0",
        "counts_per_rev": profile.counts_per_rev,
        "gear_ratio": profile.gear_ratio,
        "current_limit": profile.current_limit,
        "protocol_version": 1,
        "watchdog_ms": 20,
    }
    values.update(changes)
    return DeviceInfo(**values)  # type: ignore[arg-type]


def test_handshake_check_accepts_a_match_and_names_a_mismatch() -> None:
    profile = load_profile()
    check_handshake(profile, _info())
    with pytest.raises(ProfileError, match="counts_per_rev: profile 2000, device 4000"):
        check_handshake(profile, _info(counts_per_rev=4000))
    with pytest.raises(ProfileError, match="gear_ratio"):
        check_handshake(profile, _info(gear_ratio=43.0))
    with pytest.raises(ProfileError, match="current_limit"):
        check_handshake(profile, _info(current_limit=0.5))
