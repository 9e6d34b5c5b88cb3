"""The cross-built ELF in QEMU renders an uploaded component model (RENDER_MODEL, v2)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from backend.hardware.device import Command, DeviceError, Sample, StatusFlag
from backend.hardware.firmware_components import CRenderModel
from backend.hardware.profile import load_profile
from backend.hardware.serial_device import SerialDevice
from backend.model.render import from_toml
from tests.firmware.test_qemu import qemu_pty  # noqa: F401  (the fixture)
from tests.hardware.test_component_upload import ANGLE_ONLY, device_angle

#: Over a real pty to firmware running on the real clock (the emulator thread, QEMU).
pytestmark = pytest.mark.realtime


def test_the_elf_renders_an_uploaded_model_and_refuses_one_too_stiff_for_its_period(
    qemu_pty: str,  # noqa: F811
) -> None:
    device = SerialDevice(qemu_pty, load_profile())
    device.open()
    try:
        assert device.render_rate_hz == 2000
        # b = 0.1 N·m·s/rad at the STM32's 2 kHz: K < 400 N·m/rad, though 10 kHz would take it.
        stiff = from_toml('[[component]]\nkind = "rigidity"\npresliding_stiffness = 500.0\n')
        with pytest.raises(DeviceError, match=r"presliding_stiffness = 500 .* 2000 Hz"):
            device.upload_render_model(stiff)
        model = from_toml(ANGLE_ONLY)
        assert device.can_render(model)
        device.upload_render_model(model)
        device.start_render()
        samples: dict[int, Sample] = {}
        seq = 0
        first: Sample | None = None
        deadline = time.monotonic() + 60.0  # QEMU may run slower than real time
        while time.monotonic() < deadline:
            seq += 1
            device.write_command(Command(seq, 0.0, enable=True, estop=False))
            time.sleep(0.002)
            sample = device.read_sample()
            if sample is None or not sample.status & StatusFlag.RENDERING:
                continue
            first = first or sample
            samples[sample.seq] = sample
            if sample.device_time_us - first.device_time_us > 2_100_000:  # one plant cycle
                break
        device.stop_render()
    finally:
        device.close()
    rendered = [s for s in samples.values() if s.torque is not None]
    assert len(rendered) > 200
    phi = np.array([device_angle(s.encoder_count) for s in rendered])
    expected = CRenderModel(model, 1.0 / 2000).run(phi, 0 * phi, 0 * phi, 1.0 / 2000)
    got = np.array([s.torque for s in rendered])
    # The same C on another compiler and libm (newlib's expm1f): equal to float32 rounding.
    assert np.allclose(got, expected.torque, rtol=1e-5, atol=1e-6)
    assert np.any(expected.parts[:, 0] > 0.3) and np.any(expected.parts[:, 1] > 0.05)
