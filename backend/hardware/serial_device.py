"""The serial link to the dummy's MCU (or to the firmware emulator), over pyserial.

Protocol version 2 adds device-side rendering: after a handshake that offers it
(:attr:`SerialDevice.renders_on_device`), the host uploads the model parameters between trials
(:meth:`SerialDevice.upload_render_params`, refused with a :class:`DeviceError` naming the
parameter), starts and stops the rendering, and its commands become heartbeats. A version-1
device keeps working as before: host rendering only.

The port itself (any pyserial URL, the non-blocking frame write, the reopen after an error) is
the :class:`~backend.hardware.serial_link.SerialLink`; the RENDER_PARAMS message and the words
for its refusal are in :mod:`backend.hardware.render_params`. A reader thread owns the byte
stream and the :class:`~backend.hardware.protocol.FrameDecoder` (byte reading apart from frame
parsing); it publishes the latest sample by a single reference assignment, so the control
thread reads it without a lock.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from typing import Final

from backend.hardware import component_encoding, component_refusals
from backend.hardware.device import (
    Command,
    DeviceError,
    DeviceInfo,
    LinkCounters,
    Sample,
)
from backend.hardware.profile import DeviceProfile, check_handshake
from backend.hardware.protocol import (
    PROTOCOL_VERSION,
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
    RenderParams,
    RenderSampleMessage,
    Reply,
    ReplyResult,
    SampleMessage,
    encode,
    finite_or_zero,
)
from backend.hardware.render_params import RESULT_WORDS, build_render_params, describe_refusal
from backend.hardware.serial_link import SerialLink
from backend.hardware.serial_messages import device_info, offers_rendering, sample_from_message
from backend.hardware.serial_replies import Replies
from backend.model.params import StickSlipParams
from backend.model.render import RenderModel

HANDSHAKE_TIMEOUT_S: Final = 0.25
HANDSHAKE_ATTEMPTS: Final = 4
#: Physical viscous damping of the link and the strapped leg the passivity check counts on
#: [N·m·s/rad] (the simulated leg has 0.3; a conservative third of it).
DEFAULT_PHYSICAL_DAMPING: Final = 0.1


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
        self.replies = Replies()
        #: The current loop's bandwidth [Hz] sent with a component model (the firmware checks
        #: a slip transient's frequency against a quarter of it).
        self.current_bandwidth_hz = component_encoding.DEFAULT_BANDWIDTH_HZ
        self._request_seq = 0
        self._rendering = False
        self.link = SerialLink(url, baudrate)
        self.profile = profile
        self._kind = kind
        self.watchdog_ms = watchdog_ms if watchdog_ms > 0 else profile.watchdog_ms
        self.decoder = FrameDecoder()
        self.info: DeviceInfo | None = None
        self.fault_reports: deque[FaultReport] = deque(maxlen=64)
        self.samples_received = 0
        self._latest: Sample | None = None
        self._hello: Hello | None = None
        self._hello_event = threading.Event()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    @property
    def kind(self) -> str:
        return self._kind

    @property
    def url(self) -> str:
        """The port name or pyserial URL (an emulator sets it when it starts)."""
        return self.link.url

    @url.setter
    def url(self, url: str) -> None:
        self.link.url = url

    @property
    def write_overflows(self) -> int:
        """Frames dropped (or cut) because the link was backed up."""
        return self.link.write_overflows

    @property
    def read_errors(self) -> int:
        """Transport errors on read or write."""
        return self.link.read_errors

    @property
    def reconnects(self) -> int:
        """Times the port was reopened after a transport error."""
        return self.link.reconnects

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
        return self.info is not None and hello is not None and offers_rendering(hello)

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
        self.link.open()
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
        self.info = device_info(hello, self.url)
        return self.info

    def close(self) -> None:
        """Send a zero, disabled command, stop the reader and close the port. Idempotent."""
        if self.link.is_open:
            with contextlib.suppress(DeviceError):
                self.write_command(Command(0, 0.0, enable=False, estop=False))
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
            self._reader = None
        self.link.close()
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
        return build_render_params(
            params,
            self.profile,
            physical_damping=self.physical_damping,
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
            refusal = describe_refusal(reply, message, self.render_rate_hz)
            raise DeviceError(f"{self.url}: {refusal}")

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
                f"{RESULT_WORDS.get(reply.result, f'code {reply.result}')}"
            )
        self._rendering = True

    def stop_render(self) -> None:
        """Stop device-side rendering: the output goes to zero at once (no reply awaited)."""
        self._rendering = False
        if not self.link.is_open or not self.renders_on_device:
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
            and component_encoding.fits(model)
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
                f"(at most {component_encoding.MAX_COMPONENTS} components); render on the host"
            )
        self.upload_render_params(component_encoding.carrier_params(model))
        for part in component_encoding.model_parts(model, self.current_bandwidth_hz):
            self._request_seq += 1
            part = part._replace(seq=self._request_seq)
            reply = self.replies.request(
                self._write, encode(part), ModelReply, part.seq, f"{self.url}: RENDER_MODEL"
            )
            if reply.result != ReplyResult.OK:
                words = component_refusals.describe_refusal(
                    model,
                    reply.result,
                    reply.component,
                    reply.field,
                    reply.bound,
                    rate_hz=self.render_rate_hz,
                    damping=self.physical_damping,
                )
                raise DeviceError(f"{self.url}: device refused the render model: {words}")

    def _require_render(self, what: str) -> None:
        if not self.renders_on_device:
            version = self._hello.protocol_version if self._hello is not None else 0
            raise DeviceError(
                f"{self.url}: {what}: the device does not render the model itself "
                f"(protocol {version}, no RENDER capability); render on the host"
            )

    def _request(self, frame: bytes, seq: int, kind: str) -> Reply:
        return self.replies.request(self._write, frame, Reply, seq, f"{self.url}: {kind}")

    def _write(self, frame: bytes) -> None:
        """Write one frame without blocking (see :meth:`SerialLink.write`)."""
        self.link.write(frame)

    def _read_loop(self) -> None:
        decoder = self.decoder
        profile = self.profile
        link = self.link
        while not self._stop.is_set():
            if not link.is_open:
                return
            data = link.read()
            if data is None:  # a transport error: no sample until the port is back
                self._latest = None
                if not link.reopen(self._stop):
                    return
                continue
            if not data:
                continue
            now = time.monotonic()
            for message in decoder.feed(data):
                if isinstance(message, SampleMessage | RenderSampleMessage):
                    self.samples_received += 1
                    self._latest = sample_from_message(message, profile, now)
                elif isinstance(message, Reply | ModelReply):
                    self.replies.put(message)
                elif isinstance(message, Hello):
                    self._hello = message
                    self._hello_event.set()
                elif isinstance(message, FaultReport):
                    self.fault_reports.append(message)


__all__ = ["DeviceError", "MessageType", "SerialDevice"]
