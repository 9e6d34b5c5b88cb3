"""The device boundary: one small Protocol, the sample it yields and the command it takes.

Every device (the simulated knee, the serial link to the real dummy's MCU, the firmware emulator
reached through a pseudo-terminal) looks the same to the controller through :class:`Device`.
The protocol names everything the controller uses: the profile, whether samples stream on the
device's clock, the link's loss counters, and device-side rendering.

Device-side rendering (the contract between the controller and the serial device): a device
whose handshake offers rendering says so in :attr:`Device.renders_on_device`. The controller
then, for each trial, calls :meth:`Device.upload_render_params` (between trials only), then
:meth:`Device.start_render`; every tick it sends only the heartbeat command (zero current,
``enable`` set) and records the rendered torque, phase and θ the device reports in
:attr:`Sample.torque`, :attr:`Sample.phase` and :attr:`Sample.theta`; at the trial's end,
on any fault and on e-stop it calls :meth:`Device.stop_render`, which zeroes the output at
once. Devices without the capability return False and are driven by host rendering (the Python
model, the reference).

A trial of a whole render model (``backend/model/render.py``) goes to the device when
:meth:`Device.can_render` says the device can render it: :meth:`Device.upload_render_model`
replaces ``upload_render_params`` and the rest is the same. ``can_render`` False (the
simulated device, firmware without component models, a model the firmware cannot hold) means
host rendering.
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol, runtime_checkable

if TYPE_CHECKING:
    from backend.hardware.profile import DeviceProfile
    from backend.model.params import StickSlipParams
    from backend.model.render import RenderModel


class DeviceError(RuntimeError):
    """The device could not be reached, did not answer, or refused a request (the message
    says what, and for a refused render parameter which one)."""


class StatusFlag(enum.IntFlag):
    """Device status bits carried in every sample (``Sample.status``)."""

    NONE = 0
    ENABLED = 1 << 0  #: the amplifier output is enabled and follows the setpoint
    ESTOPPED = 1 << 1  #: an e-stop is latched in the device
    FAULTED = 1 << 2  #: at least one fault is latched (see ``Sample.faults``)
    CURRENT_LIMITED = 1 << 3  #: the setpoint was clamped to the device current limit
    WATCHDOG_ARMED = 1 << 4  #: commands are arriving; the watchdog is counting
    RENDERING = 1 << 5  #: the device renders the model itself (protocol 2)


class DeviceFault(enum.IntFlag):
    """Latched device fault bits (``Sample.faults``); cleared only by an explicit re-enable."""

    NONE = 0
    WATCHDOG = 1 << 0  #: no valid command within the watchdog time
    ESTOP = 1 << 1  #: e-stop requested by the host or the hardware button
    OVERCURRENT = 1 << 2  #: measured current above the device limit
    ENCODER = 1 << 3  #: encoder signal lost
    COMMAND_INVALID = 1 << 4  #: a command with a non-finite setpoint
    JOINT_RANGE = 1 << 5  #: φ left the allowed range while the device rendered
    VELOCITY = 1 << 6  #: |φ̇| over the limit while the device rendered
    RESET = 1 << 7  #: the independent watchdog reset a hung firmware
    INTERNAL = 1 << 15  #: firmware internal error


@functools.lru_cache(maxsize=256)
def fault_names(faults: int) -> tuple[str, ...]:
    """Lower-case names of the set bits of a :class:`DeviceFault` word, e.g. ``("watchdog",)``.

    Cached: a latched fault is reported by every sample, and the loop names it every tick
    (the enum arithmetic took 50 µs a tick)."""
    names = []
    for member in DeviceFault:
        if member is not DeviceFault.NONE and faults & member:
            names.append(str(member.name).lower())
    unknown = faults & ~sum(int(m) for m in DeviceFault)
    if unknown:
        names.append(f"unknown_0x{unknown:04x}")
    return tuple(names)


class Sample(NamedTuple):
    """The latest measurement of the device.

    Attributes:
        seq: the device's sample sequence number (wraps at 2³²).
        device_time_us: the device clock at sampling [µs].
        encoder_count: raw motor encoder count (signed, before the gear).
        joint_angle: φ, the knee joint angle [rad], after direction sign and joint zero.
        current: measured motor current [A].
        status: :class:`StatusFlag` bits.
        faults: latched :class:`DeviceFault` bits.
        last_command_seq: sequence number of the last command the device applied.
        host_time: the host clock's monotonic time when the sample arrived [s] (the
            controller's :class:`~backend.clock.Clock`); used for staleness checks.
        torque: the torque T the device presented [N·m] when it renders on the device
            (:attr:`Device.renders_on_device`); None under host rendering.
        phase: the device renderer's phase (1 stick, 0 slip); None under host rendering.
        slip_events: slips the device renderer counted since ``start_render``.
        theta: the device renderer's θ, the model object's angle [rad]; None under host
            rendering.
    """

    seq: int
    device_time_us: int
    encoder_count: int
    joint_angle: float
    current: float
    status: int
    faults: int
    last_command_seq: int
    host_time: float
    torque: float | None = None
    phase: int | None = None
    slip_events: int = 0
    theta: float | None = None


class Command(NamedTuple):
    """What the host asks of the device, once per control period; it is also the heartbeat.

    Attributes:
        seq: host command sequence number (wraps at 2³²).
        current_setpoint: motor current setpoint [A]; the device clamps it to its limit.
        enable: request the amplifier output; False commands zero current.
        estop: request (and latch) an e-stop.
        clear_faults: explicit re-enable: clears latched faults and a latched e-stop when
            ``estop`` is False; the output stays off until a later command with ``enable``.
        sample_seq: the sample sequence number this command was computed from (for
            sample-to-command latency measurement).
    """

    seq: int
    current_setpoint: float
    enable: bool
    estop: bool
    clear_faults: bool = False
    sample_seq: int = 0


#: A command that asks for nothing: zero current, output disabled.
SAFE_COMMAND = Command(seq=0, current_setpoint=0.0, enable=False, estop=False)


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """What a device reports about itself at the handshake.

    Attributes:
        device_id: identifier of the unit, e.g. ``"re35-dummy"``.
        firmware_version: ``"major.minor.patch"``.
        counts_per_rev: motor encoder counts per motor revolution (quadrature counted).
        gear_ratio: motor revolutions per joint revolution (RE35: 86).
        current_limit: device current limit [A].
        protocol_version: wire protocol version (0 for in-process devices).
        watchdog_ms: the watchdog time in effect [ms].
        render_rate_hz: the device renderer's step rate [Hz] when it renders on the device
            (:attr:`Device.renders_on_device`); 0 otherwise.
    """

    device_id: str
    firmware_version: str
    counts_per_rev: int
    gear_ratio: float
    current_limit: float
    protocol_version: int
    watchdog_ms: int
    render_rate_hz: float = 0.0


@dataclass(frozen=True, slots=True)
class LinkCounters:
    """Cumulative counts of what the link lost since the device was opened.

    Attributes:
        bad_frames: frames dropped by the host's decoder (COBS, CRC, version, type, length).
        crc_errors: of which CRC mismatches.
    """

    bad_frames: int = 0
    crc_errors: int = 0


@runtime_checkable
class Device(Protocol):
    """A knee actuator the controller can drive.

    Implementations are used from one control thread for ``read_sample`` / ``write_command``;
    ``open`` and ``close`` come from the owner's thread before and after the loop.
    """

    @property
    def kind(self) -> str:
        """``"sim"``, ``"emulator"`` or ``"serial"``."""
        ...

    @property
    def profile(self) -> DeviceProfile:
        """The dummy's profile (limits, gear, encoder, joint zero) the device was built with."""
        ...

    @property
    def streams_samples(self) -> bool:
        """True if samples arrive on the device's own clock (the controller may phase-lock its
        ticks to them); False if a sample is produced on each read."""
        ...

    @property
    def renders_on_device(self) -> bool:
        """True when the handshake offered device-side rendering (see the module docstring)."""
        ...

    def link_counters(self) -> LinkCounters:
        """Cumulative link loss counters (zeros for a device without a link)."""
        ...

    def upload_render_params(self, params: StickSlipParams) -> None:
        """Send a trial's model parameters to the device renderer; only between trials.

        Raises :class:`DeviceError` naming the parameter if the device refuses it.
        """
        ...

    def can_render(self, model: RenderModel) -> bool:
        """True if the device can render this whole render model itself (the handshake
        offered component models and the firmware can hold it); False for host rendering."""
        ...

    def upload_render_model(self, model: RenderModel) -> None:
        """Send a trial's whole render model to the device renderer; only between trials.
        :meth:`start_render` then renders it.

        Raises :class:`DeviceError` naming the component and the field if the device refuses
        it, or if it cannot render it (:meth:`can_render` is False).
        """
        ...

    def start_render(self) -> None:
        """Start rendering the uploaded parameters (the model starts stuck, T = 0)."""
        ...

    def stop_render(self) -> None:
        """Stop rendering: the output goes to zero at once. Idempotent."""
        ...

    def open(self) -> DeviceInfo:
        """Connect (and handshake); the output is disabled afterwards."""
        ...

    def close(self) -> None:
        """Command zero current and disconnect. Idempotent."""
        ...

    def read_sample(self) -> Sample | None:
        """The latest sample, or None if none has arrived yet. Never blocks for long."""
        ...

    def write_command(self, command: Command) -> None:
        """Send one command (the heartbeat)."""
        ...
