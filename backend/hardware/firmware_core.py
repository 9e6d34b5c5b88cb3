"""The C firmware core (``firmware/``) loaded into Python through its host port, with ctypes.

This is the one firmware: the STM32 build and this shared library compile the same
``firmware/core`` sources. :class:`HostCore` is one device's core with its board (encoder,
current set-point, enable, e-stop, UART buffers, an IWDG model); the Python plant supplies the
encoder count and the measured current, the caller moves time forward in ticks. :class:`CModel`
steps the float32 stick-slip model alone, in batches (parity tests, ``simulate --renderer
firmware``, benchmarks); it lives in :mod:`backend.hardware.firmware_model` and the library
binding in :mod:`backend.hardware.firmware_lib`, both re-exported here.

The library is ``firmware/build/host/libcrepitus_fw.so``, built by ``make firmware`` (or
``make -C firmware host``). Not thread-safe: one owner calls a core.
"""

from __future__ import annotations

import ctypes
from typing import Final

from backend.hardware.firmware_lib import (
    FIRMWARE_DIR,
    LIBRARY_PATH,
    Actuator,
    Config,
    DecoderStats,
    EventOut,
    FirmwareLibraryError,
    HostStatus,
    ModelParams,
    ModelState,
    build_library,
    library,
)
from backend.hardware.firmware_model import (
    CR_MAX_EVENTS,
    CModel,
    ModelRun,
    model_params,
    simulate_firmware,
)

__all__ = [
    "CR_MAX_EVENTS",
    "DEFAULT_IWDG_US",
    "DEFAULT_TICK_HZ",
    "FIRMWARE_DIR",
    "LIBRARY_PATH",
    "Actuator",
    "CModel",
    "Config",
    "DecoderStats",
    "EventOut",
    "FirmwareLibraryError",
    "HostCore",
    "HostStatus",
    "ModelParams",
    "ModelRun",
    "ModelState",
    "build_library",
    "decode_stream",
    "library",
    "make_config",
    "model_params",
    "simulate_firmware",
]

#: Default tick (render) rate of the firmware [Hz].
DEFAULT_TICK_HZ: Final = 10_000
#: Time without a watchdog kick after which the modelled IWDG resets the core [µs].
DEFAULT_IWDG_US: Final = 10_000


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

    @property
    def handle(self) -> ctypes.c_void_p:
        """The core's address, for the library's board loops (``cr_knee_run``)."""
        return self._handle

    def set_inputs(self, encoder_count: int, measured_current: float, estop: bool) -> None:
        """The board inputs for the next tick: raw count, current [A], e-stop input."""
        self._lib.cr_host_set_inputs(self._handle, int(encoder_count), measured_current, estop)

    def receive(self, data: bytes) -> int:
        """Bytes arriving on the UART; returns how many fitted in the receive buffer."""
        return int(self._lib.cr_host_rx(self._handle, data, len(data)))

    def transmit(self) -> bytes:
        """Bytes the core has queued on its UART since the last call."""
        n = self._lib.cr_host_tx(self._handle, self._out, len(self._out))
        return ctypes.string_at(self._out, n) if n else b""  # not .raw: a 16 KiB copy

    def tick(self) -> None:
        """One period of the periodic tick (``tick_us``)."""
        self._lib.cr_host_tick(self._handle)

    def step(self, encoder_count: int, measured_current: float, estop: bool) -> float:
        """Poll, then one tick with these inputs; returns the applied current [A]."""
        return float(self._step(self._handle, int(encoder_count), measured_current, estop))

    def command(self, seq: int, current_setpoint: float, flags: int, sample_seq: int) -> float:
        """A COMMAND frame arriving (encoded in C, the same bytes as
        :func:`~backend.hardware.protocol.encode`), then :meth:`poll`; returns the applied
        current [A]. The in-process simulated device's heartbeat."""
        applied = self._lib.cr_host_command(self._handle, seq, current_setpoint, flags, sample_seq)
        return float(applied)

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
    raw = out.raw  # once: each `.raw` copies the whole buffer
    payloads = []
    position = 0
    for i in range(count):
        payloads.append(raw[position : position + lengths[i]])
        position += lengths[i]
    return payloads, stats
