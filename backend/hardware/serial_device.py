"""The serial link to the dummy's MCU (or to the firmware emulator), over pyserial.

Protocol version 2 adds device-side rendering: after a handshake that offers it
(:attr:`SerialDevice.renders_on_device`), the host uploads the model parameters between trials
(:meth:`SerialDevice.upload_render_params`, refused with a :class:`DeviceError` naming the
parameter), starts and stops the rendering, and its commands become heartbeats. A version-1
device keeps working as before: host rendering only.

``serial.serial_for_url`` opens the transport, so ``/dev/ttyACM0``, ``/dev/pts/N``, ``loop://``
and ``socket://host:port`` all work. A reader thread owns the byte stream and the
:class:`~backend.hardware.protocol.FrameDecoder` (byte reading apart from frame parsing); it
publishes the latest sample by a single reference assignment, so the control thread reads it
without a lock. Writes go under a lock.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import threading
import time
from collections import deque
from typing import Final

import serial

from backend.hardware import firmware_components
from backend.hardware.device import (
    Command,
    DeviceError,
    DeviceInfo,
    LinkCounters,
    Sample,
    StatusFlag,
)
from backend.hardware.profile import DeviceProfile, check_handshake
from backend.hardware.protocol import (
    DELIMITER,
    PROTOCOL_VERSION,
    RENDER_PARAM_FIELDS,
    Capability,
    CommandFlag,
    CommandMessage,
    DecoderStats,
    FaultReport,
    FrameDecoder,
    Hello,
    HelloRequest,
    MessageType,
    ModelReply,
    RenderControl,
    RenderModelPart,
    RenderParams,
    RenderSampleMessage,
    Reply,
    ReplyResult,
    SampleMessage,
    encode,
    finite_or_zero,
)
from backend.model.actuator import GearFrictionCompensation
from backend.model.params import SYMBOLS, UNITS, StickSlipParams
from backend.model.render import RenderModel

HANDSHAKE_TIMEOUT_S: Final = 0.25
HANDSHAKE_ATTEMPTS: Final = 4
#: Protocol versions this host can drive.
SUPPORTED_VERSIONS: Final = (1, 2)
#: Physical viscous damping of the link and the strapped leg the passivity check counts on
#: [N·m·s/rad] (the simulated leg has 0.3; a conservative third of it).
DEFAULT_PHYSICAL_DAMPING: Final = 0.1
_REPLY_TIMEOUT_S: Final = 0.25
_REPLY_ATTEMPTS: Final = 4
_SYMBOL_OF: Final = {attribute: symbol for symbol, attribute in SYMBOLS.items()}
_FIELD_UNITS: Final = {
    "gear_friction": "N·m",
    "smoothing_velocity": "rad/s",
    "torque_per_amp": "N·m/A",
    "torque_limit": "N·m",
    "rad_per_count": "rad",
    "joint_zero": "rad",
    "joint_min": "rad",
    "joint_max": "rad",
    "velocity_limit": "rad/s",
    "damping": "N·m·s/rad",
    "velocity_cutoff_hz": "Hz",
    "acceleration_cutoff_hz": "Hz",
    "render_watchdog_ms": "ms",
}
_READ_TIMEOUT_S: Final = 0.005
_REOPEN_INTERVAL_S: Final = 0.1


class SerialDevice:
    """A :class:`~backend.hardware.device.Device` over a pyserial URL.

    Args:
        url: a port name or pyserial URL.
        profile: converts encoder counts to the joint angle and is checked against the
            handshake (a mismatch raises :class:`~backend.hardware.profile.ProfileError`).
        kind: reported as ``Device.kind`` (``"serial"``; ``"emulator"`` for the demo path).
        watchdog_ms: watchdog time to request at the handshake (0: the device default).
        baudrate: for real UARTs; ignored by ptys, USB CDC and sockets.
        render_watchdog_ms: the device watchdog while it renders [ms], 1…1000; None: the
            profile's ``render_watchdog_ms`` (250 ms by default).
        physical_damping: b [N·m·s/rad] for the device's passivity check of k_r (≥ 0).

    ``read_sample`` and ``write_command`` are safe from one control thread while the reader
    thread runs; ``open``/``close`` from the owner.
    """

    def __init__(
        self,
        url: str,
        profile: DeviceProfile,
        *,
        kind: str = "serial",
        watchdog_ms: int = 0,
        baudrate: int = 1_000_000,
        render_watchdog_ms: int | None = None,
        physical_damping: float = DEFAULT_PHYSICAL_DAMPING,
    ) -> None:
        if render_watchdog_ms is None:
            render_watchdog_ms = profile.render_watchdog_ms
        if not 1 <= render_watchdog_ms <= 1000:
            raise ValueError(
                f"render_watchdog_ms must be between 1 and 1000 ms, got {render_watchdog_ms}"
            )
        if not (math.isfinite(physical_damping) and physical_damping >= 0):
            raise ValueError(f"physical_damping must be ≥ 0 N·m·s/rad, got {physical_damping}")
        self.render_watchdog_ms = render_watchdog_ms
        self.physical_damping = physical_damping
        self._replies: dict[int, Reply] = {}
        self._model_replies: dict[int, ModelReply] = {}
        #: The current loop's bandwidth [Hz] sent with a component model (the firmware checks
        #: a slip transient's frequency against a quarter of it).
        self.current_bandwidth_hz = firmware_components.DEFAULT_BANDWIDTH_HZ
        self._reply_event = threading.Event()
        self._request_seq = 0
        self._rendering = False
        self.url = url
        self.profile = profile
        self._kind = kind
        self.watchdog_ms = watchdog_ms if watchdog_ms > 0 else profile.watchdog_ms
        self.baudrate = baudrate
        self.decoder = FrameDecoder()
        self.info: DeviceInfo | None = None
        self.fault_reports: deque[FaultReport] = deque(maxlen=64)
        self.samples_received = 0
        self.read_errors = 0
        self.reconnects = 0
        #: Frames dropped (or cut) because the link was backed up.
        self.write_overflows = 0
        self._resync = False
        self._port: serial.SerialBase | None = None
        self._write_lock = threading.Lock()
        self._latest: Sample | None = None
        self._hello: Hello | None = None
        self._hello_event = threading.Event()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    @property
    def kind(self) -> str:
        return self._kind

    @property
    def streams_samples(self) -> bool:
        """Samples arrive on the device's own clock (the controller may phase-lock to them)."""
        return True

    def link_counters(self) -> LinkCounters:
        """The reader's cumulative bad-frame and CRC-error counts."""
        stats = self.decoder.stats
        return LinkCounters(bad_frames=stats.bad_frames, crc_errors=stats.crc_errors)

    @property
    def renders_on_device(self) -> bool:
        """The handshake offered device-side rendering (protocol 2 with the RENDER capability)."""
        hello = self._hello
        return (
            self.info is not None
            and hello is not None
            and hello.protocol_version >= 2
            and bool(hello.capabilities & Capability.RENDER)
        )

    @property
    def render_rate_hz(self) -> int:
        """The device's render (tick) rate [Hz]; 0 for a device that does not render."""
        hello = self._hello
        return hello.render_rate_hz if hello is not None and self.renders_on_device else 0

    @property
    def stats(self) -> DecoderStats:
        """Frame counters of the reader (valid, bad, CRC errors)."""
        return self.decoder.stats

    # -- lifecycle ----------------------------------------------------------------------------

    def open(self) -> DeviceInfo:
        """Open the port, start the reader and handshake; raises :class:`DeviceError`."""
        if self._reader is not None:
            raise DeviceError(f"{self.url}: already open")
        self._port = self._open_port()
        self._stop.clear()
        self._reader = threading.Thread(
            target=self._read_loop, name=f"serial-reader {self.url}", daemon=True
        )
        self._reader.start()
        try:
            info = self.handshake()
            check_handshake(self.profile, info)
        except BaseException:
            self.close()
            raise
        return info

    def _open_port(self) -> serial.SerialBase:
        try:
            port = serial.serial_for_url(
                self.url, baudrate=self.baudrate, timeout=_READ_TIMEOUT_S, write_timeout=0.1
            )
        except (serial.SerialException, ValueError) as error:
            raise DeviceError(f"cannot open {self.url}: {error}") from None
        port.reset_input_buffer()
        return port

    def handshake(self) -> DeviceInfo:
        """Send a hello request and wait for the reply; the device output is off afterwards."""
        self._hello_event.clear()
        request = encode(HelloRequest(PROTOCOL_VERSION, self.watchdog_ms))
        self._rendering = False
        for _ in range(HANDSHAKE_ATTEMPTS):
            self._write(request)
            if self._hello_event.wait(HANDSHAKE_TIMEOUT_S):
                break
        else:
            raise DeviceError(
                f"{self.url}: no handshake reply after {HANDSHAKE_ATTEMPTS} attempts "
                f"({HANDSHAKE_TIMEOUT_S * 1000:.0f} ms each); is the firmware running?"
            )
        hello = self._hello
        assert hello is not None
        if hello.protocol_version not in SUPPORTED_VERSIONS:
            raise DeviceError(
                f"{self.url}: device speaks protocol {hello.protocol_version}, "
                f"host {', '.join(str(v) for v in SUPPORTED_VERSIONS)}"
            )
        self.info = DeviceInfo(
            device_id=hello.device_id,
            firmware_version=".".join(str(part) for part in hello.firmware_version),
            counts_per_rev=hello.counts_per_rev,
            gear_ratio=hello.gear_ratio,
            current_limit=hello.current_limit,
            protocol_version=hello.protocol_version,
            watchdog_ms=hello.watchdog_ms,
        )
        # renders_on_device reads self.info, so the rate goes in once the handshake is known.
        self.info = dataclasses.replace(self.info, render_rate_hz=float(self.render_rate_hz))
        return self.info

    def close(self) -> None:
        """Send a zero, disabled command, stop the reader and close the port. Idempotent."""
        if self._port is not None:
            with contextlib.suppress(DeviceError):
                self.write_command(Command(0, 0.0, enable=False, estop=False))
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
            self._reader = None
        if self._port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._port.close()
            self._port = None
        self._latest = None

    # -- data path ----------------------------------------------------------------------------

    def read_sample(self) -> Sample | None:
        return self._latest

    def write_command(self, command: Command) -> None:
        flags = CommandFlag.of(command.enable, command.estop, command.clear_faults)
        # A disabled command carries zero current, and a NaN setpoint never leaves the host
        # enabled (it would latch COMMAND_INVALID on the device anyway).
        setpoint = finite_or_zero(command.current_setpoint) if command.enable else 0.0
        if setpoint == 0.0 and command.current_setpoint != 0.0:
            flags &= ~CommandFlag.ENABLE
        self._write(encode(CommandMessage(command.seq, setpoint, int(flags), command.sample_seq)))

    # -- device-side rendering (protocol 2) ------------------------------------------------------

    def render_params(self, params: StickSlipParams) -> RenderParams:
        """The RENDER_PARAMS for ``params`` and this device's profile (sequence number 0)."""
        p = self.profile
        compensation = GearFrictionCompensation()
        return RenderParams(
            seq=0,
            inertia=params.inertia,
            rotary_stiffness=params.rotary_stiffness,
            kinetic_torque=params.kinetic_torque,
            max_static_torque=params.max_static_torque,
            gear_friction=p.gear_friction,
            compensation_gain=p.compensation_gain,
            smoothing_velocity=compensation.smoothing_velocity,
            torque_per_amp=p.torque_per_amp,
            torque_limit=p.torque_limit,
            rad_per_count=p.encoder_sign * 2.0 * math.pi / (p.counts_per_rev * p.gear_ratio),
            joint_zero=p.joint_zero,
            joint_min=p.joint_min,
            joint_max=p.joint_max,
            velocity_limit=p.velocity_limit,
            damping=self.physical_damping,
            velocity_cutoff_hz=50.0,
            acceleration_cutoff_hz=20.0,
            motor_sign=p.motor_sign,
            render_watchdog_ms=self.render_watchdog_ms,
        )

    def upload_render_params(self, params: StickSlipParams) -> None:
        """Send the model parameters for the next trial (between trials only).

        The device validates them (ranges, deliverable torque, and the passivity bound of k_r
        at its own period). Raises :class:`DeviceError` naming the parameter it refused, or if
        the device does not render.
        """
        self._require_render("upload_render_params")
        self._request_seq += 1
        message = self.render_params(params)._replace(seq=self._request_seq)
        reply = self._request(encode(message), self._request_seq, "RENDER_PARAMS")
        if reply.result != ReplyResult.OK:
            raise DeviceError(f"{self.url}: {describe_refusal(reply, message, self)}")

    def start_render(self) -> None:
        """Start device-side rendering with the uploaded parameters (output on at once).

        Keep sending commands with ``enable`` as heartbeats: the device watchdog
        (``render_watchdog_ms``) latches if they stop, and a command without ``enable`` ends
        the rendering with the output off. Raises :class:`DeviceError` if the device refuses
        (no parameters uploaded, a fault latched) or does not render.
        """
        self._require_render("start_render")
        self._request_seq += 1
        reply = self._request(
            encode(RenderControl(self._request_seq, 1)), self._request_seq, "RENDER_CONTROL"
        )
        if reply.result != ReplyResult.OK:
            raise DeviceError(
                f"{self.url}: device refused to start rendering: "
                f"{_RESULT_WORDS.get(reply.result, f'code {reply.result}')}"
            )
        self._rendering = True

    def stop_render(self) -> None:
        """Stop device-side rendering: the output goes to zero at once (no reply awaited)."""
        self._rendering = False
        if self._port is None or not self.renders_on_device:
            return
        self._request_seq += 1
        self._write(encode(RenderControl(self._request_seq, 0)))
        self.write_command(Command(0, 0.0, enable=False, estop=False))

    # -- component models (protocol 2 with the COMPONENTS capability) -------------------------

    def can_render(self, model: RenderModel) -> bool:
        """The device renders ``model`` itself: the handshake offered device rendering and
        component models, and the firmware can hold it (≤ 8 components of known kinds). Its
        own checks (ranges, torque, passivity at its period) run on upload."""
        hello = self._hello
        return (
            self.renders_on_device
            and hello is not None
            and bool(hello.capabilities & Capability.COMPONENTS)
            and firmware_components.fits(model)
        )

    def upload_render_model(self, model: RenderModel) -> None:
        """Send a whole render model for the next trial (between trials only).

        RENDER_PARAMS first (the actuator chain, the limits and the stick-slip parameters of
        the model's first crepitus or roughness), then RENDER_MODEL: BEGIN, the components'
        values, COMMIT. The firmware checks every value, the torque it can present and the
        passivity bound at its own period; :meth:`start_render` then renders this model.
        Raises :class:`DeviceError` naming the component and the field it refused, or if the
        device cannot render the model.
        """
        if not self.can_render(model):
            self._require_render("upload_render_model")
            raise DeviceError(
                f"{self.url}: upload_render_model: the firmware does not render component "
                "models (no COMPONENTS capability) or cannot hold this one "
                f"(at most {firmware_components.MAX_COMPONENTS} components); render on the host"
            )
        self.upload_render_params(firmware_components.carrier_params(model))
        for part in firmware_components.model_parts(model, self.current_bandwidth_hz):
            self._request_seq += 1
            reply = self._model_request(part._replace(seq=self._request_seq))
            if reply.result != ReplyResult.OK:
                words = firmware_components.describe_refusal(
                    model,
                    reply.result,
                    reply.component,
                    reply.field,
                    reply.bound,
                    rate_hz=self.render_rate_hz,
                    damping=self.physical_damping,
                )
                raise DeviceError(f"{self.url}: device refused the render model: {words}")

    def _model_request(self, part: RenderModelPart) -> ModelReply:
        frame = encode(part)
        for _ in range(_REPLY_ATTEMPTS):
            self._reply_event.clear()
            self._write(frame)
            deadline = time.monotonic() + _REPLY_TIMEOUT_S
            while time.monotonic() < deadline:
                reply = self._model_replies.pop(part.seq, None)
                if reply is not None:
                    return reply
                self._reply_event.wait(0.01)
        raise DeviceError(
            f"{self.url}: no reply to RENDER_MODEL after {_REPLY_ATTEMPTS} attempts "
            f"({_REPLY_TIMEOUT_S * 1000:.0f} ms each)"
        )

    def _require_render(self, what: str) -> None:
        if not self.renders_on_device:
            version = self._hello.protocol_version if self._hello is not None else 0
            raise DeviceError(
                f"{self.url}: {what}: the device does not render the model itself "
                f"(protocol {version}, no RENDER capability); render on the host"
            )

    def _request(self, frame: bytes, seq: int, kind: str) -> Reply:
        for _ in range(_REPLY_ATTEMPTS):
            self._reply_event.clear()
            self._write(frame)
            deadline = time.monotonic() + _REPLY_TIMEOUT_S
            while time.monotonic() < deadline:
                reply = self._replies.pop(seq, None)
                if reply is not None:
                    return reply
                self._reply_event.wait(0.01)
        raise DeviceError(
            f"{self.url}: no reply to {kind} after {_REPLY_ATTEMPTS} attempts "
            f"({_REPLY_TIMEOUT_S * 1000:.0f} ms each)"
        )

    def _write(self, frame: bytes) -> None:
        """Write one frame without ever blocking the caller.

        On a POSIX port the frame goes straight to the non-blocking descriptor: if the link is
        backed up (the device stopped reading) the frame is dropped and counted in
        ``write_overflows`` rather than stalling the control loop; the watchdog and the stale
        check handle the rest. After a partial write the next frame starts with an extra 0x00,
        so only the cut frame is lost. Other transports (``loop://``, ``socket://``) use
        pyserial's ``write``.
        """
        with self._write_lock:
            port = self._port
            if port is None:
                raise DeviceError(f"{self.url}: not open")
            fd = getattr(port, "fd", None)
            try:
                if isinstance(fd, int) and fd >= 0:
                    data = DELIMITER + frame if self._resync else frame
                    try:
                        written = os.write(fd, data)
                    except BlockingIOError:
                        written = 0
                    if written < len(data):
                        self.write_overflows += 1
                        self._resync = self._resync or written > 0
                    else:
                        self._resync = False
                else:
                    port.write(frame)
            except (serial.SerialException, OSError) as error:
                self.read_errors += 1
                raise DeviceError(f"{self.url}: write failed: {error}") from None

    def _read_loop(self) -> None:
        decoder = self.decoder
        profile = self.profile
        while not self._stop.is_set():
            port = self._port
            if port is None:
                return
            try:
                data = port.read(max(1, port.in_waiting))  # type: ignore[attr-defined]
            except (serial.SerialException, OSError, TypeError):
                self.read_errors += 1
                if not self._reopen():
                    return
                continue
            if not data:
                continue
            now = time.monotonic()
            for message in decoder.feed(data):
                if isinstance(message, SampleMessage | RenderSampleMessage):
                    self.samples_received += 1
                    self._latest = _sample(message, profile, now)
                elif isinstance(message, Reply):
                    self._replies[message.seq] = message
                    if len(self._replies) > 64:
                        self._replies.pop(next(iter(self._replies)))
                    self._reply_event.set()
                elif isinstance(message, ModelReply):
                    self._model_replies[message.seq] = message
                    if len(self._model_replies) > 64:
                        self._model_replies.pop(next(iter(self._model_replies)))
                    self._reply_event.set()
                elif isinstance(message, Hello):
                    self._hello = message
                    self._hello_event.set()
                elif isinstance(message, FaultReport):
                    self.fault_reports.append(message)

    def _reopen(self) -> bool:
        """After a transport error: close, wait, reopen the same URL until stopped."""
        self._latest = None
        with self._write_lock:
            if self._port is not None:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._port.close()
        while not self._stop.wait(_REOPEN_INTERVAL_S):
            try:
                port = self._open_port()
            except DeviceError:
                continue
            with self._write_lock:
                self._port = port
            self.reconnects += 1
            return True
        return False


def _sample(
    message: SampleMessage | RenderSampleMessage, profile: DeviceProfile, host_time: float
) -> Sample:
    """A device sample as the controller reads it; a render sample adds the device's torque
    and phase while it renders (None otherwise)."""
    sample = Sample(
        seq=message.seq,
        device_time_us=message.time_us,
        encoder_count=message.encoder_count,
        joint_angle=profile.counts_to_angle(message.encoder_count),
        current=message.current,
        status=message.status,
        faults=message.faults,
        last_command_seq=message.last_command_seq,
        host_time=host_time,
    )
    if not isinstance(message, RenderSampleMessage):
        return sample
    rendering = bool(message.status & StatusFlag.RENDERING)
    return sample._replace(
        torque=message.torque if rendering else None,
        phase=message.phase if rendering else None,
        slip_events=message.slip_events,
        theta=message.theta if rendering else None,
    )


_RESULT_WORDS: Final[dict[int, str]] = {
    ReplyResult.OUT_OF_RANGE: "out of the accepted range",
    ReplyResult.PASSIVITY: "above the passivity bound",
    ReplyResult.NOT_DELIVERABLE: "more torque than the device can deliver",
    ReplyResult.BUSY: "the device is rendering; stop it first",
    ReplyResult.NO_PARAMS: "no parameters uploaded",
    ReplyResult.FAULTED: "a fault or e-stop is latched; clear it first",
    ReplyResult.MALFORMED: "malformed request",
}


def describe_refusal(reply: Reply, sent: RenderParams, device: SerialDevice) -> str:
    """A refusal of RENDER_PARAMS in words, naming the parameter (paper symbol if it has one),
    the value sent and the device's bound, e.g. ``k_r (rotary_stiffness) = 300 N·m/rad is above
    the passivity bound 2·b/T = 200 N·m/rad at the device's 10000 Hz (b = 0.01 N·m·s/rad)``."""
    if reply.field >= len(RENDER_PARAM_FIELDS):
        words = _RESULT_WORDS.get(reply.result, f"code {reply.result}")
        return f"device refused the parameters: {words}"
    name = RENDER_PARAM_FIELDS[reply.field]
    symbol = _SYMBOL_OF.get(name)
    unit = UNITS[symbol] if symbol is not None else _FIELD_UNITS.get(name, "")
    label = f"{symbol} ({name})" if symbol is not None else name
    value = getattr(sent, name)
    shown = f"{label} = {value:g} {unit}".rstrip()
    bound = f"{reply.bound:g} {unit}".rstrip()
    if reply.result == ReplyResult.PASSIVITY:
        return (
            f"device refused {shown}: above the passivity bound 2·b/T = {bound} at the "
            f"device's {device.render_rate_hz} Hz (b = {sent.damping:g} N·m·s/rad)"
        )
    if reply.result == ReplyResult.NOT_DELIVERABLE:
        return f"device refused {shown}: more torque than it can deliver (at most {bound})"
    return f"device refused {shown}: {_RESULT_WORDS.get(reply.result, 'refused')} (bound {bound})"


__all__ = ["DeviceError", "MessageType", "SerialDevice", "describe_refusal"]
