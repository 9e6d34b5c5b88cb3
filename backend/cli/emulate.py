"""``crepitus emulate``: the dummy's firmware on a pseudo-terminal.

Prints the pty path, then serves the C firmware (handshake, 1 kHz samples, watchdog, e-stop and
fault latching, device-side rendering at 10 kHz) with the simulated knee until Ctrl-C (or
``--duration``). Point the server at it with ``crepitus serve --device serial:/dev/pts/N``.

``--qemu`` boots the STM32F405 build itself (``firmware/build/qemu/crepitus.elf``, with its
test-only plant: a prescribed shaft motion) in ``qemu-system-arm -M netduinoplus2`` with its
USART on a pty, and prints that path instead.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from backend.cli import CliError
from backend.hardware.firmware_pty import EMULATOR_TICK_US, FaultInjection, FirmwareEmulator
from backend.hardware.profile import (
    DEFAULT_PROFILE_PATH,
    DeviceProfile,
    ProfileError,
    load_profile,
)
from backend.hardware.profiled_knee import KneeTruth, build_firmware

NAME = "emulate"
HELP = "Run the firmware emulator on a pseudo-terminal (prints its path)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile",
        type=Path,
        default=DEFAULT_PROFILE_PATH,
        help="device profile TOML (default: %(default)s)",
    )
    _add_fault_arguments(parser)
    _add_dummy_arguments(parser)
    parser.add_argument(
        "--duration", type=float, default=0.0, help="stop after this many seconds (0: until Ctrl-C)"
    )
    parser.add_argument(
        "--qemu",
        action="store_true",
        help="boot the STM32F405 firmware ELF in qemu-system-arm (netduinoplus2) instead",
    )


def _add_fault_arguments(parser: argparse.ArgumentParser) -> None:
    """The faults to inject on the link and in the firmware."""
    parser.add_argument(
        "--drop-rate",
        type=float,
        default=0.0,
        help="drop this fraction of bytes, both directions (0..1)",
    )
    parser.add_argument(
        "--corrupt-rate",
        type=float,
        default=0.0,
        help="flip a bit in this fraction of bytes, both directions (0..1)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the fault injection")
    parser.add_argument(
        "--stall-at",
        type=float,
        default=None,
        metavar="S",
        help="freeze the firmware S seconds after start",
    )
    parser.add_argument(
        "--stall-ms",
        type=float,
        default=100.0,
        help="how long the stall lasts [ms] (default: %(default)s)",
    )
    parser.add_argument(
        "--disconnect-at",
        type=float,
        default=None,
        metavar="S",
        help="cut the link S seconds after start",
    )
    parser.add_argument(
        "--disconnect-ms",
        type=float,
        default=500.0,
        help="how long the link stays cut [ms] (default: %(default)s)",
    )


def _add_dummy_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the emulated dummy differs from its profile (for calibration)."""
    parser.add_argument(
        "--link-free",
        action="store_true",
        help="no leg strapped in: the free link with gravity (for calibrate)",
    )
    parser.add_argument(
        "--gear-friction",
        type=float,
        default=None,
        metavar="NM",
        help="the emulated dummy's true gear friction [N·m] (default: profile)",
    )
    parser.add_argument(
        "--joint-zero",
        type=float,
        default=None,
        metavar="RAD",
        help="the emulated dummy's true joint zero [rad] (default: profile)",
    )


#: The QEMU build of the firmware (make -C firmware qemu).
QEMU_ELF = Path(__file__).resolve().parents[2] / "firmware" / "build" / "qemu" / "crepitus.elf"


def run_qemu(duration: float) -> int:
    """Boot the firmware ELF in QEMU with USART1 on a pty; print the path; serve until done."""
    if shutil.which("qemu-system-arm") is None:
        raise CliError("--qemu needs qemu-system-arm (scripts/setup.sh installs it)")
    if not QEMU_ELF.exists():
        build = subprocess.run(
            ["make", "-s", "-C", str(QEMU_ELF.parents[2]), "qemu"], capture_output=True, text=True
        )
        if build.returncode != 0:
            raise CliError(f"cannot build {QEMU_ELF}: {build.stderr.strip()}")
    process = subprocess.Popen(
        qemu_command(QEMU_ELF),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert process.stdout is not None
    line = process.stdout.readline()
    match = re.search(r"(/dev/pts/\d+)", line)
    if match is None:
        process.kill()
        raise CliError(f"qemu-system-arm did not print a pty: {line.strip()!r}")
    path = match.group(1)
    # QEMU drops USART output while no reader holds the pty; keep one (unread) handle open.
    keeper = open(path, "rb", buffering=0)  # noqa: SIM115 - held for the whole run
    print(path, flush=True)
    print(f"crepitus emulate --qemu: {QEMU_ELF.name} on {path}; Ctrl-C to stop", file=sys.stderr)
    start = time.monotonic()
    try:
        with _stop_signals_interrupt():
            while (duration == 0 or time.monotonic() - start < duration) and process.poll() is None:
                time.sleep(0.05)
    finally:
        keeper.close()
        process.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=5)
        if process.poll() is None:
            process.kill()
        process.stdout.close()
    return 0


def qemu_command(elf: Path, serial: str = "pty", *options: str) -> list[str]:
    """The ``qemu-system-arm`` command that boots ``elf`` on an STM32F405 (``netduinoplus2``)
    with USART1 on ``serial`` (``pty``, ``file:PATH``, …), no display and no monitor;
    ``options`` go before the kernel (e.g. ``-icount shift=0``)."""
    return [
        "qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
        *options, "-serial", serial, "-kernel", str(elf),
    ]  # fmt: skip


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def _stop_signals_interrupt() -> Iterator[None]:
    """Ctrl-C and SIGTERM both end the block (quietly), even when started from a background
    job (which inherits SIGINT ignored); the previous handlers come back afterwards."""
    previous = (
        signal.signal(signal.SIGINT, signal.default_int_handler),
        signal.signal(signal.SIGTERM, _interrupt),
    )
    try:
        yield
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])


def run(args: argparse.Namespace) -> int:
    if args.duration < 0:
        raise CliError(f"--duration must be ≥ 0 s, got {args.duration}")
    if args.qemu:
        _check_qemu_arguments(args)
        return run_qemu(args.duration)
    emulator, profile = _emulator(args)
    with _stop_signals_interrupt():
        path = emulator.start()
        print(path, flush=True)
        print(f"crepitus emulate: {profile.device_id} on {path}; Ctrl-C to stop", file=sys.stderr)
        try:
            _serve(emulator, args)
        finally:
            emulator.stop()
    print(json.dumps(_summary(emulator)), file=sys.stderr)
    return 0


def _check_qemu_arguments(args: argparse.Namespace) -> None:
    injected = (
        args.drop_rate
        or args.corrupt_rate
        or args.stall_at is not None
        or args.disconnect_at is not None
        or args.link_free
        or args.gear_friction is not None
        or args.joint_zero is not None
    )
    if injected:
        raise CliError(
            "--qemu runs the real firmware binary: fault injection and --link-free, "
            "--gear-friction, --joint-zero apply only to the in-process emulator"
        )


def _emulator(args: argparse.Namespace) -> tuple[FirmwareEmulator, DeviceProfile]:
    """The in-process emulator the arguments describe (not started); :class:`CliError` for a
    bad profile or rate."""
    try:
        profile = load_profile(args.profile)
    except ProfileError as error:
        raise CliError(str(error)) from None
    try:
        injection = FaultInjection(args.drop_rate, args.corrupt_rate, args.seed)
    except ValueError as error:
        raise CliError(str(error)) from None
    if args.gear_friction is not None and args.gear_friction < 0:
        raise CliError(f"--gear-friction must be ≥ 0 N·m, got {args.gear_friction}")
    truth = KneeTruth(
        gear_friction=args.gear_friction, joint_zero=args.joint_zero, link_free=args.link_free
    )
    board = build_firmware(profile, truth=truth, substep_us=EMULATOR_TICK_US)
    return FirmwareEmulator(board, injection=injection), profile


def _serve(emulator: FirmwareEmulator, args: argparse.Namespace) -> None:
    """Run until ``--duration`` (or an interrupt), with the stall and the cut link on time."""
    start = time.monotonic()
    stalled = disconnected = False
    while args.duration == 0 or time.monotonic() - start < args.duration:
        elapsed = time.monotonic() - start
        if args.stall_at is not None and not stalled and elapsed >= args.stall_at:
            stalled = True
            emulator.stall(args.stall_ms / 1000.0)
        if args.disconnect_at is not None and not disconnected and elapsed >= args.disconnect_at:
            disconnected = True
            emulator.disconnect(args.disconnect_ms / 1000.0)
        time.sleep(0.01)


def _summary(emulator: FirmwareEmulator) -> dict[str, object]:
    """What the run's emulator saw (printed as JSON on stderr)."""
    stats = emulator.stats
    latencies = stats.latencies_us
    return {
        "samples_sent": stats.samples_sent,
        "commands_received": stats.commands_received,
        "bad_frames_in": emulator.decoder.stats.bad_frames,
        "bytes_dropped": stats.bytes_dropped,
        "bytes_corrupted": stats.bytes_corrupted,
        "late_ticks": stats.late_ticks,
        "sample_to_command_median_us": statistics.median(latencies) if latencies else None,
        "sample_to_command_p99_us": (
            sorted(latencies)[int(0.99 * (len(latencies) - 1))] if latencies else None
        ),
        "faults": emulator.core.faults,
        "watchdog_resets": emulator.core.resets,
    }
