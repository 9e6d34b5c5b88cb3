"""The simulated knee stepped in C: the simulated device's and the emulator's fast plant.

:class:`NativeKnee` is a :class:`~backend.hardware.profiled_knee.ProfiledKnee` whose physics runs
in the host library (``firmware/ports/host/host_knee.c``): the rigid-cuff knee of
:class:`~backend.model.knee.KneePlant`, the same expressions in the same order in double
precision, so a run equals the Python plant's to the bit (``tests/hardware/test_native_knee.py``).
With it the board runs its 4–10 kHz ticks of plant and firmware core in one library call
(:meth:`NativeKnee.run`) instead of two Python calls per tick.

It covers what the lab simulates: rigid cuffs, a leg left alone or moved by a
:class:`~backend.model.drive.VirtualHand` whose reference is a
:class:`~backend.model.drive.Sinusoid` or a :class:`~backend.model.drive.ConstantVelocity`.
Any other plant (cuff compliance, a prescribed trajectory, another reference) stays in Python:
:func:`supports` says which. The Python plant remains the reference model.
"""

from __future__ import annotations

import ctypes
import struct
from typing import Final

from backend.hardware.firmware_core import HostCore
from backend.hardware.firmware_lib import (
    FirmwareLibraryError,
    Knee,
    KneeReading,
    SimIo,
    library,
)
from backend.hardware.profile import DeviceProfile
from backend.model.drive import ConstantVelocity, Sinusoid, VirtualHand
from backend.model.knee import KneePlant

_NO_HAND, _SINUSOID, _CONSTANT_VELOCITY = 0, 1, 2

# The exchange block's fields as packed runs (little-endian, no implicit padding), checked
# against the ctypes layout of SimIo when an exchange is made.
#: ticks, current, estop: a read's inputs.
_READ_IN: Final = struct.Struct("<IfB")
#: ticks, current, estop, flags, seq, setpoint, sample_seq, read_ticks: a command's inputs
#: (read_ticks only for a command and a read in one call).
_COMMAND_IN: Final = struct.Struct("<IfBBxxIfII")
#: current, status, faults, encoder_count, last_command_seq, tx_pending, measured: the outputs.
_OUT: Final = struct.Struct("<f20xHHiII4xd")
#: SimStepIo from the block's ticks to sample_seq: a command's inputs (the ticks and read_ticks
#: left 0: the library counts them), then over the outputs to command_us, now_us, time_us and
#: sample_seq.
_STEP_IN: Final = struct.Struct("<IfBBxxIfII28xqqqI")
#: SimStepIo from the block's current to its end: the outputs, then time_us, sample_seq, ok.
_STEP_OUT: Final = struct.Struct("<f20xHHiII4xd16xqII")


class SimStepIo(ctypes.Structure):
    """``cr_sim_step_io`` (``ports/host/host_port.c``): the exchange block with the board's
    clock, for :func:`cr_sim_step` (the simulated device's read, with its tick counts)."""

    _fields_ = [
        ("tick_us", ctypes.c_uint32),
        ("max_ticks", ctypes.c_uint32),
        ("io", SimIo),
        ("command_us", ctypes.c_int64),
        ("now_us", ctypes.c_int64),
        ("time_us", ctypes.c_int64),
        ("sample_seq", ctypes.c_uint32),
        ("ok", ctypes.c_uint32),
    ]


def supports(plant: KneePlant) -> bool:
    """Whether ``plant`` runs in C: rigid cuffs, and no drive or a virtual hand tracking a
    sinusoid or a constant velocity (exactly those classes)."""
    drive = plant.drive
    if plant.config.cuff_stiffness is not None:
        return False
    if drive is None:
        return True
    return isinstance(drive, VirtualHand) and type(drive.reference) in (Sinusoid, ConstantVelocity)


class NativeKnee:
    """``plant`` (its constants and current state) copied into C, stepped there from now on,
    behind the profile's encoder direction, joint zero and motor direction.

    Args:
        plant: the Python plant to take over (:func:`supports` must hold); not stepped again.
        profile: the dummy's directions.
        joint_zero: the true encoder-angle offset of the anatomical zero [rad].
        dt: the board's tick [s], the only period :meth:`step` takes.

    Not thread-safe: the board's owner steps it.

    Raises:
        ValueError: ``plant`` is not one :func:`supports` covers, or ``dt`` is not > 0 s.
    """

    def __init__(
        self, plant: KneePlant, profile: DeviceProfile, joint_zero: float, dt: float
    ) -> None:
        if not supports(plant):
            raise ValueError(
                "the native knee covers rigid cuffs with no drive or a virtual hand tracking a "
                f"Sinusoid or ConstantVelocity; got {plant.config} driven by {plant.drive!r}"
            )
        self._lib = library()
        self.dt = dt
        cfg = plant.config
        substeps, h, blend = plant.substep_constants(dt)
        hand = plant.drive if isinstance(plant.drive, VirtualHand) else None
        k = Knee(
            per_amp=cfg.joint_torque_per_amp,
            damping=cfg.leg_damping,
            stiffness=cfg.leg_stiffness,
            rest=cfg.rest_angle,
            gravity=cfg.gravity_torque,
            f0=cfg.gear_friction,
            v_s=cfg.gear_friction_velocity,
            inertia=cfg.leg_inertia + cfg.link_inertia,
            limit=cfg.current_limit,
            h=h,
            blend=blend,
            motor_sign=float(profile.motor_sign),
            counts_per_radian=cfg.counts_per_radian,
            zero_counts=joint_zero * cfg.counts_per_radian,
            encoder_sign=profile.encoder_sign,
            reference=_NO_HAND,
            substeps=substeps,
            t=plant.time,
            q=plant.leg_angle,
            v=plant.leg_velocity,
            current=plant.motor_current,
            hand_torque=plant.hand_torque,
        )
        if hand is not None:
            k.hand_k, k.hand_b, k.hand_max = hand.stiffness, hand.damping, hand.max_torque
            reference = hand.reference
            if isinstance(reference, Sinusoid):
                k.reference = _SINUSOID
                k.ref_a, k.ref_f, k.ref_c = (
                    reference.amplitude, reference.frequency, reference.center,
                )  # fmt: skip
            else:
                assert isinstance(reference, ConstantVelocity)
                k.reference = _CONSTANT_VELOCITY
                k.ref_a, k.ref_f = reference.velocity, reference.start_angle
        self._knee = k
        self._ref = ctypes.byref(k)
        self._run = self._lib.cr_knee_run
        self._read = self._lib.cr_knee_read
        self._reading = KneeReading()
        self._reading_ref = ctypes.byref(self._reading)

    # -- the board's Plant -------------------------------------------------------------------

    def step(self, current_command_a: float, dt: float) -> None:
        """One tick with the current set-point [A] in device direction; ``dt`` is the tick."""
        if dt != self.dt:
            raise ValueError(f"the native knee steps its tick of {self.dt} s, not {dt!r} s")
        self._lib.cr_knee_step(self._ref, current_command_a)

    @property
    def encoder_count(self) -> int:
        """The encoder count in device direction."""
        return int(self._lib.cr_knee_encoder(self._ref))

    @property
    def motor_current(self) -> float:
        """The measured motor current in device direction [A]."""
        return float(self._lib.cr_knee_measured(self._ref))

    def run(self, core: HostCore, ticks: int, current: float, estop: bool) -> float:
        """``ticks`` board periods: the plant with the applied current ``current`` [A], then
        ``core``'s poll and tick; returns the applied current after the last [A]."""
        return float(self._run(core.handle, self._ref, ticks, current, estop))

    def read(self, core: HostCore, ticks: int, current: float, estop: bool) -> KneeReading:
        """:meth:`run`, then the plant's encoder count and measured current and the core's
        status, faults, last command and pending UART bytes, all in one library call (the
        simulated device's read). The struct is reused: read it before the next call."""
        self._read(core.handle, self._ref, ticks, current, estop, self._reading_ref)
        return self._reading

    def exchange(self, core: HostCore, tick_us: int, max_ticks: int) -> SimExchange:
        """The one-argument calls of the simulated device's read and command on ``core``,
        whose tick is ``tick_us`` [µs], in runs of at most ``max_ticks`` ticks."""
        return SimExchange(core, self, tick_us, max_ticks)

    @property
    def address(self) -> int:
        """The C struct's address (for :class:`SimExchange`)."""
        return ctypes.addressof(self._knee)

    # -- what tests and the emulator's status read -------------------------------------------

    @property
    def time(self) -> float:
        """Physics time [s] since the plant started."""
        return float(self._knee.t)

    @property
    def link_angle(self) -> float:
        """The knee (leg = link) angle [rad] from the true joint zero."""
        return float(self._knee.q)

    @property
    def link_velocity(self) -> float:
        """[rad/s]"""
        return float(self._knee.v)

    @property
    def hand_torque(self) -> float:
        """The virtual hand's torque on the leg [N·m]."""
        return float(self._knee.hand_torque)


class SimExchange:
    """The simulated device's two calls per tick, :meth:`read` and :meth:`command`, through one
    exchange block (``cr_sim_io``): the inputs are packed into it and the outputs unpacked from
    it in one ``struct`` call each, and the library call converts one argument. The same ticks
    and the same frame as :meth:`NativeKnee.read` and :meth:`HostCore.command`.

    Args:
        core: the board's core. knee: its plant (both outlive the exchange).

    Raises:
        FirmwareLibraryError: the loaded library's block is not the layout of :class:`SimIo`
            (a stale build).
    """

    def __init__(self, core: HostCore, knee: NativeKnee, tick_us: int, max_ticks: int) -> None:
        lib = library()
        step = SimStepIo()
        base = SimStepIo.io.offset
        layout = (
            _COMMAND_IN.size == SimIo.status.offset - SimIo.ticks.offset
            and _OUT.size == ctypes.sizeof(SimIo) - SimIo.current.offset
            and SimIo.measured.offset + 8 == ctypes.sizeof(SimIo)
            and _STEP_IN.size == SimStepIo.ok.offset - base - SimIo.ticks.offset
            and _STEP_OUT.size == ctypes.sizeof(SimStepIo) - base - SimIo.current.offset
        )
        lib.cr_sim_io_size.restype = lib.cr_sim_step_io_size.restype = ctypes.c_size_t
        lib.cr_sim_step.restype = None
        if (
            not layout
            or int(lib.cr_sim_io_size()) != ctypes.sizeof(SimIo)
            or int(lib.cr_sim_step_io_size()) != ctypes.sizeof(SimStepIo)
        ):
            raise FirmwareLibraryError(
                "the host library's cr_sim_io or cr_sim_step_io does not match SimIo or "
                "SimStepIo; rebuild it with make -C firmware host"
            )
        step.tick_us, step.max_ticks = tick_us, max_ticks
        io = step.io  # (a view of the block inside the step block)
        io.host = core.handle.value
        io.knee = knee.address
        self._step = step
        self._io = io
        self._keep = (core, knee)  # the block points into both
        self._ref = ctypes.byref(step, base)
        self._step_ref = ctypes.byref(step)
        self._read = lib.cr_sim_read
        self._command = lib.cr_sim_command
        self._command_read = lib.cr_sim_command_read
        self._sim_step = lib.cr_sim_step
        self._in = SimIo.ticks.offset
        self._out = SimIo.current.offset
        self._step_in = base + SimIo.ticks.offset
        self._step_out = base + SimIo.current.offset

    def read(
        self, ticks: int, current: float, estop: bool
    ) -> tuple[float, int, int, int, int, int, float]:
        """``ticks`` board periods from the applied ``current`` [A], then the reading: the
        applied current [A], status, faults, encoder count, last command, UART bytes pending
        and the measured current [A]."""
        io = self._io
        _READ_IN.pack_into(io, self._in, ticks, current, estop)
        self._read(self._ref)
        return _OUT.unpack_from(io, self._out)

    def command(
        self,
        ticks: int,
        current: float,
        estop: bool,
        command: tuple[int, float, int, int],
    ) -> tuple[float, int]:
        """``ticks`` board periods, then the COMMAND ``(seq, setpoint [A], flags,
        sample_seq)``; returns the applied current [A] and the UART bytes pending.

        Raises:
            OverflowError: the set-point does not fit a float32 (the caller sends it by
                :meth:`HostCore.command`, whose conversion gives ±inf as the C cast does).
        """
        io = self._io
        seq, setpoint, flags, sample_seq = command
        pack = _COMMAND_IN.pack_into
        pack(io, self._in, ticks, current, estop, flags, seq, setpoint, sample_seq, 0)
        self._command(self._ref)
        return io.current, io.tx_pending

    def step(
        self,
        time_us: int,
        sample_seq: int,
        current: float,
        estop: bool,
        command: tuple[tuple[int, float, int, int], int],
        now_us: int,
    ) -> tuple[float, int, int, int, int, int, float, int, int, int]:
        """:meth:`command` of ``command`` ((seq, set-point [A], flags, sample_seq), its device
        time [µs]), then :meth:`read` at ``now_us`` [µs], in one library call that counts the
        ticks of each from the board's clock ``time_us`` [µs] as the board does and moves it
        on. Returns what :meth:`read` does, then the clock after [µs], ``sample_seq`` + 1
        (mod 2³²) and 1, or 0 (and nothing done) where a run would be longer than the
        exchange's ``max_ticks`` (the same errors as :meth:`command`)."""
        (seq, setpoint, flags, command_seq), command_us = command
        step = self._step
        _STEP_IN.pack_into(
            step, self._step_in, 0, current, estop, flags, seq, setpoint, command_seq, 0,
            command_us, now_us, time_us, sample_seq,
        )  # fmt: skip
        self._sim_step(self._step_ref)
        return _STEP_OUT.unpack_from(step, self._step_out)
