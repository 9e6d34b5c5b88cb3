"""The hardware boundary: the Device protocol, the simulated knee, the serial link and the
firmware emulator. :func:`open_device` builds a device from a spec string."""

from __future__ import annotations

from backend.hardware.device import (
    SAFE_COMMAND,
    Command,
    Device,
    DeviceFault,
    DeviceInfo,
    Sample,
    StatusFlag,
)
from backend.hardware.profile import (
    DEFAULT_PROFILE_PATH,
    DeviceProfile,
    ProfileError,
    load_profile,
)

__all__ = [
    "DEFAULT_PROFILE_PATH",
    "SAFE_COMMAND",
    "Command",
    "Device",
    "DeviceFault",
    "DeviceInfo",
    "DeviceProfile",
    "ProfileError",
    "Sample",
    "StatusFlag",
    "load_profile",
    "open_device",
]

DEVICE_SPECS = ("sim", "emulator", "serial:PORT_OR_URL")


def open_device(spec: str, profile: DeviceProfile | None = None) -> Device:
    """Build the device named by ``spec`` (not yet opened: ``Controller.start`` opens it).

    Specs: ``sim`` (the simulated knee in-process), ``emulator`` (the firmware emulator on a
    pseudo-terminal in-process, reached through pyserial), ``serial:PORT_OR_URL`` (e.g.
    ``serial:/dev/ttyACM0``, ``serial:socket://host:port``). ``profile`` defaults to
    :data:`DEFAULT_PROFILE_PATH`. A serial device checks the profile against the handshake
    when opened and raises :class:`ProfileError` naming the mismatched field.
    """
    from backend.hardware.emulator_device import EmulatedSerialDevice
    from backend.hardware.serial_device import SerialDevice
    from backend.hardware.simulated import SimulatedDevice

    profile = profile if profile is not None else load_profile()
    if spec == "sim":
        return SimulatedDevice(profile)
    if spec == "emulator":
        return EmulatedSerialDevice(profile)
    if spec.startswith("serial:") and len(spec) > len("serial:"):
        return SerialDevice(spec[len("serial:") :], profile)
    raise ValueError(f"unknown device spec {spec!r} (accepted: {', '.join(DEVICE_SPECS)})")
