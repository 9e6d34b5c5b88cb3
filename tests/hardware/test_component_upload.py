"""Component models over the wire: SerialDevice ↔ pty ↔ the C firmware (RENDER_MODEL, v2)."""

from __future__ import annotations

import ctypes
import time
from collections.abc import Iterator

import numpy as np
import pytest

from backend.hardware.component_encoding import carrier_params, encode_model, model_parts
from backend.hardware.device import Command, DeviceError, Sample, StatusFlag
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.firmware_components import CRenderModel
from backend.hardware.firmware_core import HostCore, library
from backend.hardware.firmware_pty import EMULATOR_TICK_US, FirmwareEmulator
from backend.hardware.profile import load_profile
from backend.hardware.profiled_knee import build_firmware
from backend.hardware.protocol import (
    Capability,
    FrameDecoder,
    HelloRequest,
    ModelOp,
    ModelReply,
    RenderControl,
    RenderModelPart,
    Reply,
    ReplyResult,
    encode,
)
from backend.hardware.serial_device import SerialDevice
from backend.hardware.sim_device import SimulatedDevice
from backend.model.render import RenderModel, from_toml
from backend.study.presets import load_preset

PROFILE = load_profile()
#: Over a real pty to firmware running on the real clock (the emulator thread, QEMU).
pytestmark = pytest.mark.realtime
#: Angle-only components (no damping, no velocity term): the torque is a function of the
#: device's φ alone, so each sample's torque can be recomputed from its encoder count. The
#: default hand sweeps about 0.15–1.35 rad; the catch and the limit lie inside.
ANGLE_ONLY = """
[[component]]
kind = "spasticity"
stretch_direction = "flexion"
rest_angle = 0.6
passive_stiffness = 0.4
passive_damping = 0.0
threshold = 0.9
velocity_sensitivity = 0.0
reflex_stiffness = 1.5
reflex_saturation = 0.3
[[component]]
kind = "contracture"
limit_angle = 1.1
end_feel = "firm"
damping = 0.0
max_torque = 1.0
"""


@pytest.fixture
def device() -> Iterator[EmulatedSerialDevice]:
    dev = EmulatedSerialDevice(PROFILE)
    dev.open()
    yield dev
    dev.close()


def heartbeats(device: SerialDevice, device_s: float, timeout_s: float = 20.0) -> list[Sample]:
    """Heartbeats until the samples read span ``device_s`` of device time (the host may be
    slow on a loaded machine; the device's clock is what counts)."""
    samples: dict[int, Sample] = {}
    seq = 0
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        seq += 1
        device.write_command(Command(seq, 0.0, enable=True, estop=False))
        sample = device.read_sample()
        if sample is not None:
            samples[sample.seq] = sample
            first = min(samples)
            if sample.device_time_us - samples[first].device_time_us >= device_s * 1e6:
                break
        time.sleep(0.001)
    return list(samples.values())


def device_angle(count: int) -> float:
    """φ as the firmware computes it, in float32: rad_per_count·count − joint_zero."""
    p = PROFILE
    per_count = np.float32(p.encoder_sign * 2.0 * np.pi / (p.counts_per_rev * p.gear_ratio))
    return float(per_count * np.float32(count) - np.float32(p.joint_zero))


def test_an_uploaded_model_renders_the_torque_the_host_port_computes(
    device: EmulatedSerialDevice,
) -> None:
    model = from_toml(ANGLE_ONLY)
    assert device.can_render(model)
    device.upload_render_model(model)
    device.start_render()
    try:
        samples = heartbeats(device, 2.1)  # one whole cycle of the default hand (0.5 Hz)
    finally:
        device.stop_render()
    rendered = [s for s in samples if s.status & StatusFlag.RENDERING and s.torque is not None]
    assert len(rendered) > 100
    reference = CRenderModel(model, 1.0 / device.render_rate_hz)
    phi = np.array([device_angle(s.encoder_count) for s in rendered])
    expected = reference.run(phi, np.zeros(len(phi)), np.zeros(len(phi)), 1e-4)
    got = np.array([s.torque for s in rendered], dtype=np.float32)
    assert np.array_equal(got, expected.torque), np.max(np.abs(got - expected.torque))
    # Both components were exercised: the catch and the contracture's end-feel.
    assert np.any(expected.parts[:, 0] > 0.3) and np.any(expected.parts[:, 1] > 0.05)
    assert np.ptp(phi) > 0.3 and np.any(phi > 1.15)


def test_a_preset_with_a_shared_trigger_uploads_and_renders_slips(
    device: EmulatedSerialDevice,
) -> None:
    model = load_preset("crepitus-grinding")  # roughness + a slip transient that follows it
    assert [k for k, _ in encode_model(model)] == [2, 3]
    assert len(model_parts(model, 1000.0)) > 4  # more values than one frame carries
    device.upload_render_model(model)
    device.start_render()
    try:
        samples = heartbeats(device, 1.5)
    finally:
        device.stop_render()
    rendered = [s for s in samples if s.torque is not None]
    assert rendered and max(s.slip_events for s in rendered) >= 3
    peak = model.peak_torque()
    assert max(abs(s.torque or 0.0) for s in rendered) <= peak + 1e-6


def test_a_refused_model_names_the_component_and_field_and_cannot_start(
    device: EmulatedSerialDevice,
) -> None:
    stiff: RenderModel = from_toml(
        '[[component]]\nkind = "rigidity"\nname = "tone"\npresliding_stiffness = 3000.0\n'
    )
    # b = 0.1 N·m·s/rad (SerialDevice's default) at 10 kHz: K < 2000 N·m/rad in total.
    with pytest.raises(DeviceError) as refused:
        device.upload_render_model(stiff)
    words = str(refused.value)
    assert "'tone' (rigidity): presliding_stiffness = 3000 N·m/rad" in words
    assert "passivity bound 2·b/T = 2000 N·m/rad" in words and "10000 Hz" in words
    with pytest.raises(DeviceError, match="no parameters uploaded"):
        device.start_render()
    beyond = from_toml(
        '[[component]]\nkind = "crepitus"\n'
        '[[component]]\nkind = "contracture"\nlimit_angle = 2.3\nend_feel = "soft"\n'
    )
    with pytest.raises(DeviceError, match=r"'contracture' \(contracture\): limit_angle = 2.3 rad"):
        device.upload_render_model(beyond)
    # A good model after a refusal is accepted and renders.
    device.upload_render_model(load_preset("rigidity-lead-pipe"))
    device.start_render()
    device.stop_render()


class ComponentlessEmulatedDevice(EmulatedSerialDevice):
    """The emulator running the same C core configured as firmware 2.0 before component
    models: it renders the stick-slip model but offers no COMPONENTS capability."""

    def open(self):  # type: ignore[no-untyped-def]
        board = build_firmware(self.profile, None, None, EMULATOR_TICK_US)
        config = board.core.config
        config.capabilities |= 1 << 31  # CR_CAP_WITHHOLD_COMPONENTS
        board.core = HostCore(config)
        self.emulator = FirmwareEmulator(board)
        self.url = self.emulator.start()
        try:
            return SerialDevice.open(self)
        except BaseException:
            self.emulator.stop()
            raise


def test_firmware_without_the_capability_cannot_render_a_model() -> None:
    model = load_preset("rigidity-lead-pipe")
    old = ComponentlessEmulatedDevice(PROFILE)
    old.open()
    try:
        assert old.renders_on_device  # it still renders the paper model itself
        assert old._hello is not None and not old._hello.capabilities & Capability.COMPONENTS
        assert not old.can_render(model)
        with pytest.raises(DeviceError, match="no COMPONENTS capability"):
            old.upload_render_model(model)
    finally:
        old.close()
    simulated = SimulatedDevice(PROFILE)
    assert not simulated.can_render(model)
    with pytest.raises(DeviceError, match="does not render component models"):
        simulated.upload_render_model(model)


def test_a_model_the_firmware_cannot_hold_is_not_renderable(
    device: EmulatedSerialDevice,
) -> None:
    nine = from_toml('[[component]]\nkind = "rigidity"\ntorque = 0.1\n' * 9)
    assert not device.can_render(nine)
    with pytest.raises(DeviceError, match="at most 8 components"):
        device.upload_render_model(nine)
    assert device.can_render(load_preset("spasticity-mas3"))


def test_the_c_core_reads_the_python_render_model_frames() -> None:
    """Every RENDER_MODEL part Python encodes is decoded by the C core field for field, and
    the C core's MODEL_REPLY decodes in Python (the two sides of one layout)."""

    class CPart(ctypes.Structure):
        _fields_ = [
            ("seq", ctypes.c_uint32),
            ("op", ctypes.c_uint8),
            ("component", ctypes.c_uint8),
            ("kind", ctypes.c_uint8),
            ("offset", ctypes.c_uint8),
            ("count", ctypes.c_uint8),
            ("value", ctypes.c_float * 28),
        ]

    class CReply(ctypes.Structure):
        _fields_ = [
            ("seq", ctypes.c_uint32),
            ("op", ctypes.c_uint8),
            ("result", ctypes.c_uint8),
            ("component", ctypes.c_uint8),
            ("field", ctypes.c_uint8),
            ("bound", ctypes.c_float),
        ]

    lib = library()
    lib.cr_wire_decode_render_model.argtypes = [
        ctypes.c_char_p,
        ctypes.c_size_t,
        ctypes.POINTER(CPart),
    ]
    lib.cr_wire_encode_model_reply.argtypes = [
        ctypes.POINTER(CReply),
        ctypes.c_char_p,
        ctypes.c_size_t,
    ]
    lib.cr_wire_encode_model_reply.restype = ctypes.c_size_t
    parts = model_parts(load_preset("crepitus-grinding"), 1000.0)
    for seq, part in enumerate(parts, start=1):
        part = part._replace(seq=seq)
        decoder = FrameDecoder()
        (decoded,) = list(decoder.feed(b"\x00" + encode(part)))
        as_float32 = tuple(float(np.float32(v)) for v in part.values)
        assert decoded == part._replace(values=as_float32)
        raw = decoder.last_payload[2:-2]
        c = CPart()
        assert lib.cr_wire_decode_render_model(raw, len(raw), ctypes.byref(c)) == 1
        assert (c.seq, c.op, c.component, c.kind, c.offset) == part[:5]
        assert tuple(c.value[: c.count]) == as_float32
    assert parts[0].op == ModelOp.BEGIN and parts[-1].op == ModelOp.COMMIT
    out = ctypes.create_string_buffer(64)
    n = lib.cr_wire_encode_model_reply(ctypes.byref(CReply(77, 2, 2, 1, 4, 1999.5)), out, len(out))
    (reply,) = list(FrameDecoder().feed(b"\x00" + out.raw[:n]))
    assert reply == ModelReply(77, 2, 2, 1, 4, 1999.5)
    with pytest.raises(ValueError, match="at most 28 values"):
        encode(RenderModelPart(1, ModelOp.VALUES, 0, 1, 0, (0.0,) * 29))


def test_a_repeated_commit_gets_the_same_answer_and_a_stray_one_is_malformed() -> None:
    """A COMMIT whose reply was lost is sent again by the host (same seq): the core answers it
    as before instead of refusing an empty staging area; another seq is malformed."""
    board = build_firmware(PROFILE, None, None, EMULATOR_TICK_US)
    core = board.core
    decoder = FrameDecoder()

    def ask(*messages: object) -> list[object]:
        for message in messages:
            core.receive(encode(message))  # type: ignore[arg-type]
        core.poll()
        return [m for m in decoder.feed(core.transmit()) if not hasattr(m, "encoder_count")]

    ask(HelloRequest(2, 0))
    host = SerialDevice("", PROFILE)
    params = host.render_params(carrier_params(load_preset("rigidity-lead-pipe")))._replace(seq=1)
    parts = [
        p._replace(seq=seq)
        for seq, p in enumerate(model_parts(load_preset("rigidity-lead-pipe"), 1000.0), start=2)
    ]
    replies = ask(params, *parts)
    commit = parts[-1]
    assert [r.result for r in replies if isinstance(r, ModelReply)] == [0] * len(parts)
    (again,) = ask(commit)
    assert again == ModelReply(commit.seq, ModelOp.COMMIT, 0, 255, 255, 0.0)
    (stray,) = ask(commit._replace(seq=commit.seq + 1))
    assert isinstance(stray, ModelReply) and stray.result == 7  # malformed: nothing staged


def test_an_upload_begun_and_not_committed_cannot_start_rendering() -> None:
    """A RENDER_MODEL upload cut after BEGIN (the host gave up) leaves nothing to start: not
    the model it was replacing, nor RENDER_PARAMS' stick-slip."""
    board = build_firmware(PROFILE, None, None, EMULATOR_TICK_US)
    core = board.core
    decoder = FrameDecoder()

    def ask(*messages: object) -> list[object]:
        for message in messages:
            core.receive(encode(message))  # type: ignore[arg-type]
        core.poll()
        return [m for m in decoder.feed(core.transmit()) if isinstance(m, Reply | ModelReply)]

    ask(HelloRequest(2, 0))
    host = SerialDevice("", PROFILE)
    model = load_preset("spasticity-mas1")
    params = host.render_params(carrier_params(model))._replace(seq=1)
    begin, *values, commit = model_parts(model, 1000.0)
    ask(params, begin._replace(seq=2), *(v._replace(seq=3) for v in values))
    (refused,) = ask(RenderControl(4, 1))
    assert refused.result == ReplyResult.NO_PARAMS
    (committed,) = ask(commit._replace(seq=5))
    assert committed.result == ReplyResult.OK
    (started,) = ask(RenderControl(6, 1))
    assert started.result == ReplyResult.OK
