"""Device-side rendering's parameter upload (protocol 2): the RENDER_PARAMS message for a trial's
model and the dummy's profile, and the device's refusal of it in words.

Pure: the :class:`~backend.hardware.serial_device.SerialDevice` sends the message and hands a
refusing REPLY here.
"""

from __future__ import annotations

import math
from typing import Final

from backend.hardware.profile import DeviceProfile
from backend.hardware.protocol import RENDER_PARAM_FIELDS, RenderParams, Reply, ReplyResult
from backend.model.actuator import GearFrictionCompensation
from backend.model.params import SYMBOLS, UNITS, StickSlipParams

#: The velocity and acceleration filters of the device's own estimator [Hz].
DEVICE_VELOCITY_CUTOFF_HZ: Final = 50.0
DEVICE_ACCELERATION_CUTOFF_HZ: Final = 20.0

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

#: A REPLY's result code in words.
RESULT_WORDS: Final[dict[int, str]] = {
    ReplyResult.OUT_OF_RANGE: "out of the accepted range",
    ReplyResult.PASSIVITY: "above the passivity bound",
    ReplyResult.NOT_DELIVERABLE: "more torque than the device can deliver",
    ReplyResult.BUSY: "the device is rendering; stop it first",
    ReplyResult.NO_PARAMS: "no parameters uploaded",
    ReplyResult.FAULTED: "a fault or e-stop is latched; clear it first",
    ReplyResult.MALFORMED: "malformed request",
}


def build_render_params(
    params: StickSlipParams,
    profile: DeviceProfile,
    *,
    physical_damping: float,
    render_watchdog_ms: int,
    seq: int = 0,
) -> RenderParams:
    """The RENDER_PARAMS for ``params`` on the dummy of ``profile``.

    Args:
        params: the trial's stick-slip model.
        profile: the dummy's gear, encoder, limits and friction compensation.
        physical_damping: b [N·m·s/rad] the device's passivity check of k_r counts on.
        render_watchdog_ms: the device watchdog while it renders [ms].
        seq: the request's sequence number (echoed in the REPLY).
    """
    p = profile
    return RenderParams(
        seq=seq,
        inertia=params.inertia,
        rotary_stiffness=params.rotary_stiffness,
        kinetic_torque=params.kinetic_torque,
        max_static_torque=params.max_static_torque,
        gear_friction=p.gear_friction,
        compensation_gain=p.compensation_gain,
        smoothing_velocity=GearFrictionCompensation().smoothing_velocity,
        torque_per_amp=p.torque_per_amp,
        torque_limit=p.torque_limit,
        rad_per_count=p.encoder_sign * 2.0 * math.pi / (p.counts_per_rev * p.gear_ratio),
        joint_zero=p.joint_zero,
        joint_min=p.joint_min,
        joint_max=p.joint_max,
        velocity_limit=p.velocity_limit,
        damping=physical_damping,
        velocity_cutoff_hz=DEVICE_VELOCITY_CUTOFF_HZ,
        acceleration_cutoff_hz=DEVICE_ACCELERATION_CUTOFF_HZ,
        motor_sign=p.motor_sign,
        render_watchdog_ms=render_watchdog_ms,
    )


def describe_refusal(reply: Reply, sent: RenderParams, render_rate_hz: int) -> str:
    """A refusal of RENDER_PARAMS in words, naming the parameter (paper symbol if it has one),
    the value sent and the device's bound, e.g. ``k_r (rotary_stiffness) = 300 N·m/rad is above
    the passivity bound 2·b/T = 200 N·m/rad at the device's 10000 Hz (b = 0.01 N·m·s/rad)``;
    ``render_rate_hz`` is the device's render rate [Hz] (its period T = 1/rate)."""
    if reply.field >= len(RENDER_PARAM_FIELDS):
        words = RESULT_WORDS.get(reply.result, f"code {reply.result}")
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
            f"device's {render_rate_hz} Hz (b = {sent.damping:g} N·m·s/rad)"
        )
    if reply.result == ReplyResult.NOT_DELIVERABLE:
        return f"device refused {shown}: more torque than it can deliver (at most {bound})"
    return f"device refused {shown}: {RESULT_WORDS.get(reply.result, 'refused')} (bound {bound})"
