import pytest

from backend.hardware import open_device
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.serial_device import SerialDevice
from backend.hardware.simulated import SimulatedDevice


def test_specs_build_the_right_devices() -> None:
    assert isinstance(open_device("sim"), SimulatedDevice)
    emulated = open_device("emulator")
    assert isinstance(emulated, EmulatedSerialDevice) and emulated.kind == "emulator"
    serial = open_device("serial:loop://")
    assert isinstance(serial, SerialDevice) and serial.url == "loop://"
    assert serial.kind == "serial"


@pytest.mark.parametrize("spec", ["", "serial:", "usb", "simulated"])
def test_unknown_specs_list_what_is_accepted(spec: str) -> None:
    with pytest.raises(ValueError, match="accepted: sim, emulator, serial:PORT_OR_URL"):
        open_device(spec)


def test_emulator_spec_opens_a_real_pty_and_closes_cleanly() -> None:
    device = open_device("emulator")
    info = device.open()
    try:
        assert isinstance(device, EmulatedSerialDevice)
        assert device.url.startswith("/dev/")
        assert info.protocol_version == 2  # the C firmware answers the host's version 2
    finally:
        device.close()
