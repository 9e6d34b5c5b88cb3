"""The hardware boundary: the Device protocol, the in-process simulated device, the serial link
and the firmware emulator. :func:`open_device` builds a device from a spec string.

Files: ``device.py`` (the protocol), ``sim_device.py`` (the in-process simulated device, the
default), ``profiled_knee.py`` (the simulated knee physics behind a profile, shared by the
simulated device and the emulator), ``firmware_core.py`` (ctypes binding of the C firmware core
in ``firmware/``), ``firmware_board.py`` (that core with the simulated knee behind its HAL),
``firmware_pty.py`` (the firmware emulator: the board on a pty), ``emulator_device.py`` (the
``emulator`` spec: a serial device talking to that emulator), ``serial_device.py``,
``protocol.py``, ``profile.py``, ``realtime.py``."""

from __future__ import annotations

from typing import Literal, NamedTuple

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
    "DeviceSpec",
    "ProfileError",
    "Sample",
    "StatusFlag",
    "load_profile",
    "open_device",
    "parse_device_spec",
]

DEVICE_SPECS = ("sim", "emulator", "serial:PORT_OR_URL")


class DeviceSpec(NamedTuple):
    """A parsed device string: ``kind`` and, for ``serial``, the pyserial port or URL."""

    kind: Literal["sim", "emulator", "serial"]
    url: str = ""


def parse_device_spec(spec: str) -> DeviceSpec:
    """Parse ``sim``, ``emulator`` or ``serial:PORT_OR_URL``; :class:`ValueError` names what is
    accepted. The one parser of the device string (settings, ``serve``, ``calibrate``)."""
    if spec == "sim":
        return DeviceSpec("sim")
    if spec == "emulator":
        return DeviceSpec("emulator")
    if spec.startswith("serial:") and len(spec) > len("serial:"):
        return DeviceSpec("serial", spec[len("serial:") :])
    raise ValueError(
        f"device must be sim, emulator or serial:PORT (a pyserial port or URL, e.g. "
        f"serial:/dev/ttyACM0), got {spec!r}"
    )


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
    from backend.hardware.sim_device import SimulatedDevice

    parsed = parse_device_spec(spec)
    profile = profile if profile is not None else load_profile()
    if parsed.kind == "sim":
        return SimulatedDevice(profile)
    if parsed.kind == "emulator":
        return EmulatedSerialDevice(profile)
    return SerialDevice(parsed.url, profile)
