"""The device profile: the version-controlled description of one physical dummy (TOML).

The profile says how to turn encoder counts into a joint angle and a joint torque into a motor
current, what the safe range is, and what the gear friction is. The simulated device and the
firmware emulator are built from the same profile; a real device's handshake is checked against
it (:func:`check_handshake`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Final

from backend.hardware.device import DeviceInfo

#: ``profiles/re35_dummy.toml`` at the repository root: the RE35 dummy of the paper.
DEFAULT_PROFILE_PATH: Final = Path(__file__).resolve().parents[2] / "profiles" / "re35_dummy.toml"


class ProfileError(ValueError):
    """A profile that cannot be used: names the file, the field, and what is accepted."""


@dataclass(frozen=True, slots=True)
class DeviceProfile:
    """One dummy's constants. Angles in rad, torques in N·m, currents in A.

    Attributes:
        device_id: identifier the firmware reports at the handshake.
        counts_per_rev: motor encoder counts per motor revolution (after ×4 decoding).
        gear_ratio: motor revolutions per joint revolution (RE35 + gear: 86).
        torque_constant: k_t, motor torque constant [N·m/A], motor side.
        gear_efficiency: η, gearhead efficiency in (0, 1].
        amplifier_scale: amplifier transconductance [A/V] (the ADS 50/5 set-value scaling); the
            firmware uses it to turn a current setpoint into a set-value voltage.
        current_limit: the largest motor current ever commanded [A].
        encoder_sign: +1 or −1: direction of the encoder relative to knee flexion.
        motor_sign: +1 or −1: direction of positive current relative to flexion torque.
        joint_zero: encoder-derived angle that is the anatomical zero [rad].
        joint_min: smallest allowed joint angle φ [rad].
        joint_max: largest allowed joint angle φ [rad].
        velocity_limit: largest allowed |φ̇| [rad/s].
        gear_friction: kinetic friction of the reduction gear, joint side [N·m] (paper: ≈ 0.2).
        compensation_gain: fraction of ``gear_friction`` the controller cancels, 0…1; below 1 so
            the remaining friction damps the rendered stiffness (passivity).
        watchdog_ms: device watchdog time [ms] while the host renders (its commands carry the
            current).
        render_watchdog_ms: device watchdog time [ms] while the device renders the model
            itself (the host's commands are only heartbeats), 1…1000, 250 by default (key
            optional in ``[device]``). The controller uses it as its stale-sample limit during
            device-rendered trials: a host stall shorter than this neither drops the torque nor
            cuts the trial.
        min_new_sample_fraction: a trial in which fewer than this fraction of control ticks
            got a new sample is flagged ``degraded`` in its quality (section ``[quality]``,
            optional, 0.9 by default).
    """

    device_id: str
    counts_per_rev: int
    gear_ratio: float
    torque_constant: float
    gear_efficiency: float
    amplifier_scale: float
    current_limit: float
    encoder_sign: int
    motor_sign: int
    joint_zero: float
    joint_min: float
    joint_max: float
    velocity_limit: float
    gear_friction: float
    compensation_gain: float
    watchdog_ms: int
    render_watchdog_ms: int = 250
    min_new_sample_fraction: float = 0.9

    @property
    def torque_per_amp(self) -> float:
        """Joint torque per motor current [N·m/A]: N · k_t · η."""
        return self.torque_constant * self.gear_ratio * self.gear_efficiency

    @property
    def torque_limit(self) -> float:
        """Joint torque at the current limit [N·m]."""
        return self.current_limit * self.torque_per_amp

    def counts_to_angle(self, count: int) -> float:
        """φ [rad] for a raw motor encoder count."""
        turns = count / (self.counts_per_rev * self.gear_ratio)
        return self.encoder_sign * turns * 2.0 * math.pi - self.joint_zero

    def angle_to_counts(self, angle: float) -> int:
        """The raw encoder count for φ [rad] (inverse of :meth:`counts_to_angle`, rounded)."""
        turns = (angle + self.joint_zero) / (2.0 * math.pi) * self.encoder_sign
        return round(turns * self.counts_per_rev * self.gear_ratio)

    def with_updates(self, **changes: float | int | str) -> DeviceProfile:
        """A validated copy with some fields replaced."""
        updated = replace(self, **changes)  # type: ignore[arg-type]
        _validate(updated, "<updated profile>")
        return updated


# section → field names; the TOML file is organised in these sections.
_SECTIONS: Final[dict[str, tuple[str, ...]]] = {
    "device": ("device_id", "watchdog_ms", "render_watchdog_ms"),
    "encoder": ("counts_per_rev", "gear_ratio", "encoder_sign"),
    "motor": (
        "torque_constant",
        "gear_efficiency",
        "amplifier_scale",
        "current_limit",
        "motor_sign",
    ),
    "joint": ("joint_zero", "joint_min", "joint_max", "velocity_limit"),
    "friction": ("gear_friction", "compensation_gain"),
    "quality": ("min_new_sample_fraction",),
}
#: Sections a profile file may leave out (their fields keep the dataclass defaults).
_OPTIONAL_SECTIONS: Final = frozenset({"quality"})
#: Keys a section may leave out (they keep the dataclass defaults).
_OPTIONAL_KEYS: Final = frozenset({"render_watchdog_ms"})
_INT_FIELDS: Final = {
    "counts_per_rev",
    "encoder_sign",
    "motor_sign",
    "watchdog_ms",
    "render_watchdog_ms",
}


def _validate(profile: DeviceProfile, where: str) -> None:
    def bad(name: str, rule: str) -> ProfileError:
        return ProfileError(f"{where}: {name} = {getattr(profile, name)!r}: {rule}")

    if not profile.device_id or len(profile.device_id.encode("ascii", "replace")) > 16:
        raise bad("device_id", "must be 1–16 ASCII characters")
    for name in ("gear_ratio", "torque_constant", "amplifier_scale", "current_limit"):
        if not getattr(profile, name) > 0.0:
            raise bad(name, "must be > 0")
    if profile.counts_per_rev <= 0:
        raise bad("counts_per_rev", "must be a positive integer")
    for name in ("encoder_sign", "motor_sign"):
        if getattr(profile, name) not in (-1, 1):
            raise bad(name, "must be +1 or -1")
    if not profile.joint_min < profile.joint_max:
        raise bad("joint_min", f"must be < joint_max ({profile.joint_max!r})")
    if not profile.velocity_limit > 0.0:
        raise bad("velocity_limit", "must be > 0 rad/s")
    if profile.gear_friction < 0.0:
        raise bad("gear_friction", "must be ≥ 0 N·m")
    if not 0.0 < profile.gear_efficiency <= 1.0:
        raise bad("gear_efficiency", "must be in (0, 1]")
    if not 0.0 <= profile.compensation_gain <= 1.0:
        raise bad("compensation_gain", "must be between 0 and 1")
    if not 1 <= profile.watchdog_ms <= 1000:
        raise bad("watchdog_ms", "must be an integer between 1 and 1000 ms")
    if not 1 <= profile.render_watchdog_ms <= 1000:
        raise bad("render_watchdog_ms", "must be an integer between 1 and 1000 ms")
    if not 0.0 <= profile.min_new_sample_fraction <= 1.0:
        raise bad("min_new_sample_fraction", "must be between 0 and 1")


def parse_profile(text: str, where: str = "<profile>") -> DeviceProfile:
    """Parse and validate profile TOML text; :class:`ProfileError` names what is wrong."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ProfileError(f"{where}: not valid TOML: {error}") from None
    unknown_sections = sorted(set(data) - set(_SECTIONS))
    if unknown_sections:
        raise ProfileError(
            f"{where}: unknown section(s) {', '.join(unknown_sections)} "
            f"(accepted: {', '.join(_SECTIONS)})"
        )
    values: dict[str, object] = {}
    for section, names in _SECTIONS.items():
        table = data.get(section)
        if table is None and section in _OPTIONAL_SECTIONS:
            continue
        if not isinstance(table, dict):
            raise ProfileError(f"{where}: missing section [{section}] with {', '.join(names)}")
        unknown = sorted(set(table) - set(names))
        if unknown:
            raise ProfileError(
                f"{where}: [{section}] unknown key(s) {', '.join(unknown)} "
                f"(accepted: {', '.join(names)})"
            )
        for name in names:
            if name not in table:
                if name in _OPTIONAL_KEYS:
                    continue
                raise ProfileError(f"{where}: [{section}] missing key {name}")
            values[name] = _coerce(table[name], name, f"{where}: [{section}] {name}")
    profile = DeviceProfile(**values)  # type: ignore[arg-type]
    _validate(profile, where)
    return profile


def _coerce(value: object, name: str, where: str) -> object:
    if name == "device_id":
        if not isinstance(value, str):
            raise ProfileError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProfileError(f"{where} must be a number, got {value!r}")
    if name in _INT_FIELDS:
        if not isinstance(value, int):
            raise ProfileError(f"{where} must be an integer, got {value!r}")
        return value
    if not math.isfinite(value):
        raise ProfileError(f"{where} must be finite, got {value!r}")
    return float(value)


def load_profile(path: Path | str = DEFAULT_PROFILE_PATH) -> DeviceProfile:
    """Read and validate a profile file; :class:`ProfileError` for a missing or bad file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ProfileError(f"cannot read profile {path}: {error.strerror}") from None
    return parse_profile(text, str(path))


def dump_profile(profile: DeviceProfile, header: str = "") -> str:
    """TOML text for ``profile`` that :func:`parse_profile` reads back unchanged."""
    lines = [f"# {line}" for line in header.splitlines()]
    for section, names in _SECTIONS.items():
        if lines:
            lines.append("")
        lines.append(f"[{section}]")
        for name in names:
            value = getattr(profile, name)
            rendered = f'"{value}"' if isinstance(value, str) else repr(value)
            lines.append(f"{name} = {rendered}")
    return "\n".join(lines) + "\n"


def check_handshake(profile: DeviceProfile, info: DeviceInfo) -> None:
    """Refuse a device whose handshake disagrees with the profile, naming the field.

    Compared: device_id, counts_per_rev, gear_ratio, current_limit (the device limit must not
    be below the profile's). Raises :class:`ProfileError`.
    """
    mismatches = []
    if info.device_id != profile.device_id:
        mismatches.append(f"device_id: profile {profile.device_id!r}, device {info.device_id!r}")
    if info.counts_per_rev != profile.counts_per_rev:
        mismatches.append(
            f"counts_per_rev: profile {profile.counts_per_rev}, device {info.counts_per_rev}"
        )
    if not math.isclose(info.gear_ratio, profile.gear_ratio, rel_tol=1e-4):
        mismatches.append(f"gear_ratio: profile {profile.gear_ratio}, device {info.gear_ratio}")
    if info.current_limit + 1e-6 < profile.current_limit:
        mismatches.append(
            f"current_limit: profile {profile.current_limit} A exceeds the device's "
            f"{info.current_limit} A"
        )
    if mismatches:
        raise ProfileError("profile does not match the device handshake: " + "; ".join(mismatches))


PROFILE_FIELDS: Final = tuple(f.name for f in fields(DeviceProfile))
