"""The C firmware core (``firmware/``) loaded into Python through its host port, with ctypes.

This is the one firmware: the STM32 build and this shared library compile the same
``firmware/core`` sources. :class:`HostCore` is one device's core with its board (encoder,
current set-point, enable, e-stop, UART buffers, an IWDG model); the Python plant supplies the
encoder count and the measured current, the caller moves time forward in ticks. :class:`CModel`
steps the float32 stick-slip model alone, in batches (parity tests, ``simulate --renderer
firmware``, benchmarks).

The library is ``firmware/build/host/libcrepitus_fw.so``, built by ``make firmware`` (or
``make -C firmware host``). Not thread-safe: one owner calls a core.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from backend.model.actuator import ActuatorChain
from backend.model.drive import Trajectory, VirtualHand
from backend.model.estimator import MotionEstimator
from backend.model.knee import KneePlant
from backend.model.params import StickSlipParams
from backend.model.simulation import TRACE_COLUMNS, Trace
from backend.model.stick_slip import Phase

FIRMWARE_DIR: Final = Path(__file__).resolve().parents[2] / "firmware"
LIBRARY_PATH: Final = FIRMWARE_DIR / "build" / "host" / "libcrepitus_fw.so"
#: Default tick (render) rate of the firmware [Hz].
DEFAULT_TICK_HZ: Final = 10_000
#: Events the C model records per step (``CR_MAX_EVENTS``).
CR_MAX_EVENTS: Final = 8
#: Time without a watchdog kick after which the modelled IWDG resets the core [µs].
DEFAULT_IWDG_US: Final = 10_000


class FirmwareLibraryError(RuntimeError):
    """The host library is missing and could not be built."""


class Config(ctypes.Structure):
    """``cr_config`` (firmware/core/firmware.h)."""

    _fields_ = [
        ("device_id", ctypes.c_char * 16),
        ("counts_per_rev", ctypes.c_uint32),
        ("gear_ratio", ctypes.c_float),
        ("current_limit", ctypes.c_float),
        ("watchdog_ms", ctypes.c_uint16),
        ("tick_hz", ctypes.c_uint32),
        ("sample_hz", ctypes.c_uint32),
        ("max_protocol", ctypes.c_uint8),
        ("capabilities", ctypes.c_uint32),
    ]


class ModelParams(ctypes.Structure):
    """``cr_model_params``: J [kg·m²], k_r [N·m/rad], T_k [N·m], T_smax [N·m]."""

    _fields_ = [
        ("inertia", ctypes.c_float),
        ("stiffness", ctypes.c_float),
        ("kinetic", ctypes.c_float),
        ("max_static", ctypes.c_float),
    ]


class ModelState(ctypes.Structure):
    """``cr_model_state``."""

    _fields_ = [
        ("theta", ctypes.c_float),
        ("theta_dot", ctypes.c_float),
        ("phi", ctypes.c_float),
        ("phi_dot", ctypes.c_float),
        ("phase", ctypes.c_uint8),
        ("direction", ctypes.c_int8),
        ("theta_ref", ctypes.c_float),
        ("phi_ref", ctypes.c_float),
        ("slip_x0", ctypes.c_float),
        ("slip_v0", ctypes.c_float),
        ("slip_time", ctypes.c_float),
        ("slip_time_lo", ctypes.c_float),
    ]


class Actuator(ctypes.Structure):
    """``cr_actuator``."""

    _fields_ = [
        ("gear_friction", ctypes.c_float),
        ("compensation_gain", ctypes.c_float),
        ("smoothing_velocity", ctypes.c_float),
        ("torque_per_amp", ctypes.c_float),
        ("torque_limit", ctypes.c_float),
    ]


class EventOut(ctypes.Structure):
    """``cr_event_out``: a phase change in step ``step``, ``offset`` [s] into it."""

    _fields_ = [("step", ctypes.c_uint32), ("offset", ctypes.c_float), ("phase", ctypes.c_uint8)]


class DecoderStats(ctypes.Structure):
    """``cr_decoder_stats``."""

    _fields_ = [
        ("frames", ctypes.c_uint32),
        ("bad_frames", ctypes.c_uint32),
        ("crc_errors", ctypes.c_uint32),
        ("oversize", ctypes.c_uint32),
        ("bytes_in", ctypes.c_uint32),
        ("startup_discards", ctypes.c_uint32),
    ]


class HostStatus(ctypes.Structure):
    """``cr_host_status``: what the core and its board are doing now."""

    _fields_ = [
        ("time_us", ctypes.c_uint64),
        ("current", ctypes.c_float),
        ("enable", ctypes.c_uint8),
        ("rendering", ctypes.c_uint8),
        ("phase", ctypes.c_uint8),
        ("watchdog_armed", ctypes.c_uint8),
        ("faults", ctypes.c_uint16),
        ("status", ctypes.c_uint16),
        ("torque", ctypes.c_float),
        ("phi", ctypes.c_float),
        ("phi_dot", ctypes.c_float),
        ("theta", ctypes.c_float),
        ("slip_events", ctypes.c_uint32),
        ("commands_received", ctypes.c_uint32),
        ("samples_sent", ctypes.c_uint32),
        ("output_overflows", ctypes.c_uint32),
        ("rx_overflows", ctypes.c_uint32),
        ("resets", ctypes.c_uint32),
        ("tick_hz", ctypes.c_uint32),
        ("decoder", DecoderStats),
        ("encoder_count", ctypes.c_int32),
        ("measured", ctypes.c_float),
        ("last_command_seq", ctypes.c_uint32),
        ("last_command_us", ctypes.c_uint64),
        ("watchdog_ms", ctypes.c_uint16),
        ("render_watchdog_ms", ctypes.c_uint16),
        ("enabled", ctypes.c_uint8),
        ("protocol", ctypes.c_uint8),
        ("sample_seq", ctypes.c_uint32),
    ]


_lib: ctypes.CDLL | None = None


def build_library() -> Path:
    """Build the host library with ``make -C firmware host``; returns its path."""
    try:
        subprocess.run(
            ["make", "-s", "-C", str(FIRMWARE_DIR), "host"],
            check=True,
            capture_output=True,
            text=True,
        )
    except (OSError, subprocess.CalledProcessError) as error:
        detail = getattr(error, "stderr", "") or str(error)
        raise FirmwareLibraryError(
            f"cannot build {LIBRARY_PATH} (make -C firmware host): {detail.strip()}"
        ) from None
    return LIBRARY_PATH


def library() -> ctypes.CDLL:
    """The loaded host library, built first if it is missing."""
    global _lib
    if _lib is not None:
        return _lib
    if not LIBRARY_PATH.exists():
        build_library()
    lib = ctypes.CDLL(str(LIBRARY_PATH))
    p, u8p = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8)
    size_t, f32 = ctypes.c_size_t, ctypes.c_float
    f32p = ctypes.POINTER(ctypes.c_float)
    lib.cr_host_size.restype = size_t
    lib.cr_host_init.argtypes = [p, ctypes.POINTER(Config), ctypes.c_uint32]
    lib.cr_host_set_inputs.argtypes = [p, ctypes.c_int32, f32, ctypes.c_bool]
    lib.cr_host_rx.argtypes = [p, ctypes.c_char_p, size_t]
    lib.cr_host_rx.restype = size_t
    lib.cr_host_tx.argtypes = [p, ctypes.c_char_p, size_t]
    lib.cr_host_tx.restype = size_t
    lib.cr_host_tick.argtypes = [p]
    lib.cr_host_poll.argtypes = [p]
    lib.cr_host_elapse.argtypes = [p, ctypes.c_uint32]
    lib.cr_host_elapse.restype = ctypes.c_int
    lib.cr_host_step.argtypes = [p, ctypes.c_int32, f32, ctypes.c_bool]
    lib.cr_host_step.restype = f32
    lib.cr_host_status_get.argtypes = [p, ctypes.POINTER(HostStatus)]
    lib.cr_model_run.argtypes = [
        ctypes.POINTER(ModelParams),
        ctypes.POINTER(ModelState),
        size_t,
        f32p,
        f32p,
        f32p,
        f32,
        f32p,
        u8p,
        f32p,
        ctypes.POINTER(EventOut),
        size_t,
        ctypes.POINTER(ctypes.c_uint32),
    ]
    lib.cr_model_run.restype = size_t
    lib.cr_model_step_export.argtypes = [
        ctypes.POINTER(ModelParams),
        ctypes.POINTER(ModelState),
        f32,
        f32,
        f32,
        f32,
    ]
    lib.cr_model_step_export.restype = f32
    lib.cr_actuator_current_export.argtypes = [ctypes.POINTER(Actuator), f32, f32]
    lib.cr_actuator_current_export.restype = f32
    lib.cr_wire_decode_stream.argtypes = [
        ctypes.c_char_p,
        size_t,
        ctypes.c_char_p,
        size_t,
        ctypes.POINTER(ctypes.c_uint32),
        size_t,
        ctypes.POINTER(DecoderStats),
    ]
    lib.cr_wire_decode_stream.restype = size_t
    _lib = lib
    return lib


def model_params(params: StickSlipParams) -> ModelParams:
    """The C layout of ``params`` (float32)."""
    return ModelParams(
        params.inertia, params.rotary_stiffness, params.kinetic_torque, params.max_static_torque
    )


@dataclass(frozen=True)
class ModelRun:
    """The float32 model's outputs over a batch: T [N·m], phase (1 stick), θ [rad], events."""

    torque: npt.NDArray[np.float32]
    phase: npt.NDArray[np.uint8]
    theta: npt.NDArray[np.float32]
    #: (step index, offset [s] into the step, phase entered), at most ``events_cap``.
    events: list[tuple[int, float, int]]
    event_total: int


class CModel:
    """The C core's stick-slip model stepped from Python, keeping its state between batches."""

    def __init__(self, params: StickSlipParams, phi: float = 0.0, phi_dot: float = 0.0) -> None:
        self._lib = library()
        self.params = model_params(params)
        self.state = ModelState(0.0, phi_dot, phi, phi_dot, 1, 0, 0.0, phi, 0.0, 0.0, 0.0, 0.0)

    def run(
        self,
        phi: npt.ArrayLike,
        phi_dot: npt.ArrayLike,
        phi_ddot: npt.ArrayLike,
        dt: float,
        events_cap: int = 100_000,
    ) -> ModelRun:
        """Step once per sample of the shaft's φ [rad], φ̇ [rad/s], φ̈ [rad/s²], period dt [s]."""
        a = np.ascontiguousarray(phi, dtype=np.float32)
        b = np.ascontiguousarray(phi_dot, dtype=np.float32)
        c = np.ascontiguousarray(phi_ddot, dtype=np.float32)
        n = len(a)
        if len(b) != n or len(c) != n:
            raise ValueError("phi, phi_dot and phi_ddot must have the same length")
        torque = np.zeros(n, dtype=np.float32)
        phase = np.zeros(n, dtype=np.uint8)
        theta = np.zeros(n, dtype=np.float32)
        events = (EventOut * max(1, events_cap))()
        total = ctypes.c_uint32(0)
        f32p = ctypes.POINTER(ctypes.c_float)
        written = self._lib.cr_model_run(
            ctypes.byref(self.params),
            ctypes.byref(self.state),
            n,
            a.ctypes.data_as(f32p),
            b.ctypes.data_as(f32p),
            c.ctypes.data_as(f32p),
            dt,
            torque.ctypes.data_as(f32p),
            phase.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
            theta.ctypes.data_as(f32p),
            events,
            events_cap,
            ctypes.byref(total),
        )
        found = [(events[i].step, events[i].offset, events[i].phase) for i in range(written)]
        return ModelRun(torque, phase, theta, found, total.value)

    def step(self, phi: float, phi_dot: float, phi_ddot: float, dt: float) -> float:
        """One step; returns T [N·m]."""
        return float(
            self._lib.cr_model_step_export(
                ctypes.byref(self.params), ctypes.byref(self.state), phi, phi_dot, phi_ddot, dt
            )
        )


def make_config(
    *,
    device_id: str,
    counts_per_rev: int,
    gear_ratio: float,
    current_limit: float,
    watchdog_ms: int = 20,
    tick_hz: int = DEFAULT_TICK_HZ,
    sample_hz: int = 1000,
    max_protocol: int = 2,
) -> Config:
    """A ``cr_config`` for a board with these constants."""
    ident = device_id.encode("ascii")
    if len(ident) > 16:
        raise ValueError(f"device_id must be ≤ 16 ASCII bytes, got {device_id!r}")
    if tick_hz % sample_hz:
        raise ValueError(f"tick_hz ({tick_hz}) must be a multiple of sample_hz ({sample_hz})")
    return Config(
        ident,
        counts_per_rev,
        gear_ratio,
        current_limit,
        watchdog_ms,
        tick_hz,
        sample_hz,
        max_protocol,
        0,
    )


class HostCore:
    """One C firmware core on the host board. Not thread-safe: one owner calls it.

    Args:
        config: the board constants (:func:`make_config`).
        iwdg_us: the modelled independent watchdog's time [µs] (0: none).
    """

    def __init__(self, config: Config, iwdg_us: int = DEFAULT_IWDG_US) -> None:
        self._lib = library()
        self.config = config
        self._buffer = ctypes.create_string_buffer(int(self._lib.cr_host_size()) + 16)
        self._handle = ctypes.c_void_p(ctypes.addressof(self._buffer))
        self._out = ctypes.create_string_buffer(16384)
        self._status = HostStatus()
        self._lib.cr_host_init(self._handle, ctypes.byref(config), iwdg_us)
        self.tick_us = 1_000_000 // config.tick_hz
        self._step = self._lib.cr_host_step

    def set_inputs(self, encoder_count: int, measured_current: float, estop: bool) -> None:
        """The board inputs for the next tick: raw count, current [A], e-stop input."""
        self._lib.cr_host_set_inputs(self._handle, int(encoder_count), measured_current, estop)

    def receive(self, data: bytes) -> int:
        """Bytes arriving on the UART; returns how many fitted in the receive buffer."""
        return int(self._lib.cr_host_rx(self._handle, data, len(data)))

    def transmit(self) -> bytes:
        """Bytes the core has queued on its UART since the last call."""
        n = self._lib.cr_host_tx(self._handle, self._out, len(self._out))
        return self._out.raw[:n]

    def tick(self) -> None:
        """One period of the periodic tick (``tick_us``)."""
        self._lib.cr_host_tick(self._handle)

    def step(self, encoder_count: int, measured_current: float, estop: bool) -> float:
        """Poll, then one tick with these inputs; returns the applied current [A]."""
        return float(self._step(self._handle, int(encoder_count), measured_current, estop))

    def poll(self) -> None:
        """The main loop's work: received frames handled, watchdog kicked."""
        self._lib.cr_host_poll(self._handle)

    def elapse_hung(self, us: int) -> bool:
        """Board time passes with the core hung; True if the IWDG reset it now."""
        return bool(self._lib.cr_host_elapse(self._handle, us))

    def status(self) -> HostStatus:
        """A fresh snapshot of the core (one struct, reused)."""
        self._lib.cr_host_status_get(self._handle, ctypes.byref(self._status))
        return self._status

    @property
    def applied_current(self) -> float:
        """The set-point at the amplifier now [A] (0 when the output is off)."""
        return float(self.status().current)


def decode_stream(data: bytes, max_frames: int = 1024) -> tuple[list[bytes], DecoderStats]:
    """The C decoder over a byte stream: the valid payloads (CRC included) and its counters."""
    lib = library()
    out = ctypes.create_string_buffer(max(1, len(data)))
    lengths = (ctypes.c_uint32 * max_frames)()
    stats = DecoderStats()
    count = lib.cr_wire_decode_stream(
        data, len(data), out, len(out), lengths, max_frames, ctypes.byref(stats)
    )
    payloads = []
    position = 0
    for i in range(count):
        payloads.append(out.raw[position : position + lengths[i]])
        position += lengths[i]
    return payloads, stats


def simulate_firmware(
    params: StickSlipParams,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float = 0.001,
) -> Trace:
    """:func:`backend.model.simulation.simulate` with the C core's float32 model as renderer.

    The same trace (columns, events) as the Python renderer: prescribed motion feeds the true
    φ, φ̇, φ̈; the virtual hand runs the simulated knee, the estimator and the actuator chain,
    with the model step done by the firmware core at period ``dt`` [s].
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if dt > duration:
        raise ValueError(f"dt ({dt} s) must not exceed duration ({duration} s)")
    chain = ActuatorChain()
    n = round(duration / dt)
    columns = {name: np.zeros(n + 1) for name in TRACE_COLUMNS}
    events: list[tuple[float, Phase]] = []
    t: npt.NDArray[np.float64] = np.arange(n + 1, dtype=np.float64) * dt
    columns["t"] = t
    if isinstance(drive, VirtualHand):
        plant = KneePlant(None, drive)
        per_rad = plant.config.counts_per_radian
        estimator = MotionEstimator()
        phi = round(plant.link_angle * per_rad) / per_rad
        estimator.reset(phi)
        model = CModel(params, phi=phi)
        columns["phi"][0] = phi
        columns["phase"][0] = 1
        command = 0.0
        for i in range(1, n + 1):
            plant.step(command, dt)
            phi = round(plant.link_angle * per_rad) / per_rad
            velocity, acceleration = estimator.update(phi, dt)
            batch = model.run([phi], [velocity], [acceleration], dt, events_cap=CR_MAX_EVENTS)
            torque = float(batch.torque[0])
            events.extend(((i - 1) * dt + offset, Phase(p)) for _, offset, p in batch.events)
            command = chain.current(torque, velocity)
            columns["phi"][i] = phi
            columns["phi_dot"][i] = velocity
            columns["theta"][i] = float(batch.theta[0])
            columns["torque"][i] = torque
            columns["phase"][i] = int(batch.phase[0])
            columns["command"][i] = command
            columns["hand_torque"][i] = plant.hand_torque
    else:
        kinematics = np.array([drive.kinematics(float(x)) for x in t])
        phi0, v0, _ = kinematics[0]
        model = CModel(params, phi=float(phi0), phi_dot=float(v0))
        run = model.run(kinematics[1:, 0], kinematics[1:, 1], kinematics[1:, 2], dt)
        columns["phi"] = kinematics[:, 0].copy()
        columns["phi_dot"] = kinematics[:, 1].copy()
        columns["theta"][1:] = run.theta
        columns["torque"][1:] = run.torque
        columns["phase"][0] = 1
        columns["phase"][1:] = run.phase
        columns["command"] = np.array(
            [
                chain.current(float(T), float(v))
                for T, v in zip(columns["torque"], columns["phi_dot"], strict=True)
            ]
        )
        events = [(step * dt + offset, Phase(p)) for step, offset, p in run.events]
    return Trace(columns, tuple(events))
