"""What a :class:`~backend.hardware.serial_device.SerialDevice` makes of the device's messages:
the HELLO as the :class:`~backend.hardware.device.DeviceInfo` (checked against the protocol
versions this host drives) and a SAMPLE or RENDER_SAMPLE as the controller's
:class:`~backend.hardware.device.Sample`. Pure.
"""

from __future__ import annotations

from typing import Final

from backend.hardware.device import DeviceError, DeviceInfo, Sample, StatusFlag
from backend.hardware.profile import DeviceProfile
from backend.hardware.protocol import Capability, Hello, RenderSampleMessage, SampleMessage

#: Protocol versions this host can drive.
SUPPORTED_VERSIONS: Final = (1, 2)


def offers_rendering(hello: Hello) -> bool:
    """The device renders the model itself: protocol 2 with the RENDER capability."""
    return hello.protocol_version >= 2 and bool(hello.capabilities & Capability.RENDER)


def device_info(hello: Hello, url: str) -> DeviceInfo:
    """The handshake's result; :class:`DeviceError` naming ``url`` if the device speaks a
    protocol version this host cannot drive."""
    if hello.protocol_version not in SUPPORTED_VERSIONS:
        raise DeviceError(
            f"{url}: device speaks protocol {hello.protocol_version}, "
            f"host {', '.join(str(v) for v in SUPPORTED_VERSIONS)}"
        )
    return DeviceInfo(
        device_id=hello.device_id,
        firmware_version=".".join(str(part) for part in hello.firmware_version),
        counts_per_rev=hello.counts_per_rev,
        gear_ratio=hello.gear_ratio,
        current_limit=hello.current_limit,
        protocol_version=hello.protocol_version,
        watchdog_ms=hello.watchdog_ms,
        render_rate_hz=float(hello.render_rate_hz) if offers_rendering(hello) else 0.0,
    )


def sample_from_message(
    message: SampleMessage | RenderSampleMessage, profile: DeviceProfile, host_time: float
) -> Sample:
    """A device sample as the controller reads it, received at ``host_time`` [s, the host's
    monotonic clock]; a render sample adds the device's torque and phase while it renders
    (None otherwise)."""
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
