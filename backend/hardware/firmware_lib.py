"""The host port's shared library (``firmware/build/host/libcrepitus_fw.so``) and its C layouts.

:func:`library` loads it (building it with ``make -C firmware host`` when it is missing) and
declares every exported function; the ``ctypes.Structure`` classes mirror the C structs of
``firmware/core`` field for field, so a change to one of those headers must change its class
here. :mod:`backend.hardware.firmware_core` and :mod:`backend.hardware.firmware_model` use it.
"""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path
from typing import Final

FIRMWARE_DIR: Final = Path(__file__).resolve().parents[2] / "firmware"
LIBRARY_PATH: Final = FIRMWARE_DIR / "build" / "host" / "libcrepitus_fw.so"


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


def _out_of_date() -> bool:
    """Whether the library is missing or older than a source it is built from (the core, the
    host port, the HAL header, the Makefile): a checkout that changed the C since the last
    build must not load the old library."""
    if not LIBRARY_PATH.exists():
        return True
    built = LIBRARY_PATH.stat().st_mtime
    sources = [FIRMWARE_DIR / "Makefile", FIRMWARE_DIR / "hal.h"]
    for folder in (FIRMWARE_DIR / "core", FIRMWARE_DIR / "ports" / "host"):
        sources += [*folder.glob("*.c"), *folder.glob("*.h")]
    return any(path.stat().st_mtime > built for path in sources if path.exists())


def library() -> ctypes.CDLL:
    """The loaded host library, built first if it is missing or out of date."""
    global _lib
    if _lib is not None:
        return _lib
    if _out_of_date():
        build_library()
    lib = ctypes.CDLL(str(LIBRARY_PATH))
    try:
        _declare_board(lib)
        _declare_model(lib)
        _declare_wire(lib)
        _declare_knee(lib)
    except AttributeError as error:  # a function this version needs is missing
        raise FirmwareLibraryError(
            f"{LIBRARY_PATH} is not the library of this checkout ({error}); rebuild it with "
            "make -C firmware host"
        ) from None
    _lib = lib
    return lib


def _declare_board(lib: ctypes.CDLL) -> None:
    """The host board's functions (``ports/host/host_port.c``, ``cr_host_*``)."""
    p, size_t, f32 = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_float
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
    lib.cr_host_command.argtypes = [p, ctypes.c_uint32, f32, ctypes.c_uint8, ctypes.c_uint32]
    lib.cr_host_command.restype = f32


class Knee(ctypes.Structure):
    """``cr_knee`` (``ports/host/host_knee.h``): the host knee's constants and state."""

    _fields_ = [
        *(
            (name, ctypes.c_double)
            for name in (
                "per_amp", "damping", "stiffness", "rest", "gravity", "f0", "v_s", "inertia",
                "ref_a", "ref_f", "ref_c", "hand_k", "hand_b", "hand_max", "limit", "h",
                "blend", "motor_sign", "counts_per_radian", "zero_counts",
            )
        ),
        ("encoder_sign", ctypes.c_int32),
        ("reference", ctypes.c_int32),
        ("substeps", ctypes.c_int32),
        ("pad", ctypes.c_int32),
        *(
            (name, ctypes.c_double)
            for name in ("t", "q", "v", "current", "hand_torque", "acceleration")
        ),
    ]  # fmt: skip


class KneeReading(ctypes.Structure):
    """``cr_knee_reading`` (``ports/host/host_port.c``): what the simulated device's sample is
    made of after a run of ticks (:func:`cr_knee_read`)."""

    _fields_ = [
        ("measured", ctypes.c_double),
        ("applied", ctypes.c_float),
        ("encoder_count", ctypes.c_int32),
        ("last_command_seq", ctypes.c_uint32),
        ("tx_pending", ctypes.c_uint32),
        ("status", ctypes.c_uint16),
        ("faults", ctypes.c_uint16),
    ]


class SimIo(ctypes.Structure):
    """``cr_sim_io`` (``ports/host/host_port.c``): the simulated device's exchange block, whose
    address is the only argument of :func:`cr_sim_read`, :func:`cr_sim_command` and
    :func:`cr_sim_command_read`."""

    _fields_ = [
        ("host", ctypes.c_void_p),
        ("knee", ctypes.c_void_p),
        ("ticks", ctypes.c_uint32),
        ("current", ctypes.c_float),
        ("estop", ctypes.c_uint8),
        ("flags", ctypes.c_uint8),
        ("pad", ctypes.c_uint16),
        ("seq", ctypes.c_uint32),
        ("setpoint", ctypes.c_float),
        ("sample_seq", ctypes.c_uint32),
        ("read_ticks", ctypes.c_uint32),
        ("status", ctypes.c_uint16),
        ("faults", ctypes.c_uint16),
        ("encoder_count", ctypes.c_int32),
        ("last_command_seq", ctypes.c_uint32),
        ("tx_pending", ctypes.c_uint32),
        ("pad2", ctypes.c_uint32),
        ("measured", ctypes.c_double),
    ]


def _declare_knee(lib: ctypes.CDLL) -> None:
    """The host knee (``ports/host/host_knee.c``) and the board loop that steps it."""
    knee = ctypes.POINTER(Knee)
    lib.cr_knee_size.restype = ctypes.c_size_t
    lib.cr_knee_step.argtypes = [knee, ctypes.c_double]
    lib.cr_knee_encoder.argtypes = [knee]
    lib.cr_knee_encoder.restype = ctypes.c_int32
    lib.cr_knee_measured.argtypes = [knee]
    lib.cr_knee_measured.restype = ctypes.c_double
    lib.cr_knee_run.argtypes = [
        ctypes.c_void_p, knee, ctypes.c_uint32, ctypes.c_float, ctypes.c_bool
    ]
    lib.cr_knee_run.restype = ctypes.c_float
    lib.cr_knee_read.argtypes = [
        ctypes.c_void_p, knee, ctypes.c_uint32, ctypes.c_float, ctypes.c_bool,
        ctypes.POINTER(KneeReading),
    ]  # fmt: skip
    lib.cr_sim_io_size.restype = ctypes.c_size_t
    # No argtypes: the one argument is a byref() of a SimIo, passed as it is (no conversion).
    lib.cr_sim_read.restype = None
    lib.cr_sim_command.restype = None
    lib.cr_sim_command_read.restype = None


def _declare_model(lib: ctypes.CDLL) -> None:
    """The model and actuator exports (batches and single steps)."""
    size_t, f32 = ctypes.c_size_t, ctypes.c_float
    f32p, u8p = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_uint8)
    params, state = ctypes.POINTER(ModelParams), ctypes.POINTER(ModelState)
    lib.cr_model_run.argtypes = [
        params,
        state,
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
    lib.cr_model_step_export.argtypes = [params, state, f32, f32, f32, f32]
    lib.cr_model_step_export.restype = f32
    lib.cr_actuator_current_export.argtypes = [ctypes.POINTER(Actuator), f32, f32]
    lib.cr_actuator_current_export.restype = f32


def _declare_wire(lib: ctypes.CDLL) -> None:
    """The frame decoder over a byte stream (wire transcripts, fuzzing)."""
    size_t = ctypes.c_size_t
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
    lib.cr_wire_decode_stream_of.argtypes = [*lib.cr_wire_decode_stream.argtypes, ctypes.c_int]
    lib.cr_wire_decode_stream_of.restype = size_t
