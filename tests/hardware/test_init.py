import pytest

from backend.hardware import DeviceSpec, open_device, parse_device_spec
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.serial_device import SerialDevice
from backend.hardware.sim_device import SimulatedDevice


def test_specs_build_the_right_devices() -> None:
    assert isinstance(open_device("sim"), SimulatedDevice)
    emulated = open_device("emulator")
    assert isinstance(emulated, EmulatedSerialDevice) and emulated.kind == "emulator"
    serial = open_device("serial:loop://")
    assert isinstance(serial, SerialDevice) and serial.url == "loop://"
    assert serial.kind == "serial"


@pytest.mark.parametrize("spec", ["", "serial:", "usb", "simulated"])
def test_unknown_specs_list_what_is_accepted(spec: str) -> None:
    with pytest.raises(ValueError, match="device must be sim, emulator or serial:PORT"):
        open_device(spec)
    with pytest.raises(ValueError, match="device must be sim, emulator or serial:PORT"):
        parse_device_spec(spec)


def test_the_one_parser_splits_kind_and_url() -> None:
    assert parse_device_spec("sim") == DeviceSpec("sim", "")
    assert parse_device_spec("emulator").kind == "emulator"
    assert parse_device_spec("serial:socket://h:1") == DeviceSpec("serial", "socket://h:1")


@pytest.mark.realtime
def test_emulator_spec_opens_a_real_pty_and_closes_cleanly() -> None:
    device = open_device("emulator")
    info = device.open()
    try:
        assert isinstance(device, EmulatedSerialDevice)
        assert device.url.startswith("/dev/")
        assert info.protocol_version == 2  # the C firmware answers the host's version 2
    finally:
        device.close()
