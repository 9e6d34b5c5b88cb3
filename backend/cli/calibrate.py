"""``crepitus calibrate``: measure the joint zero and the gear friction, write an updated profile.

Slow constant-velocity sweeps with the link free (no leg strapped in). Against the emulator
(``--device emulator``) the emulated dummy's true friction and zero are set with
``--emulator-gear-friction`` / ``--emulator-joint-zero``, so the result can be checked.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from backend.cli import CliError
from backend.control.calibration import CalibrationError, SweepPlan, calibrate
from backend.hardware import open_device, parse_device_spec
from backend.hardware.device import Device, DeviceError
from backend.hardware.emulator_device import EmulatedSerialDevice
from backend.hardware.profile import DEFAULT_PROFILE_PATH, ProfileError, dump_profile, load_profile
from backend.hardware.profiled_knee import KneeTruth
from backend.hardware.sim_device import SimulatedDevice

NAME = "calibrate"
HELP = "Measure joint zero and gear friction by constant-velocity sweeps; write a profile."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--device", default="emulator", help="sim, emulator or serial:PORT (default: emulator)"
    )
    parser.add_argument(
        "--profile",
        type=Path,
        default=DEFAULT_PROFILE_PATH,
        help="profile to start from (default: %(default)s)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where to write the updated profile (default: <profile>_calibrated.toml next to it)",
    )
    parser.add_argument("--speed", type=float, default=0.3, help="sweep speed [rad/s]")
    parser.add_argument("--low", type=float, default=None, help="sweep low end [rad]")
    parser.add_argument("--high", type=float, default=None, help="sweep high end [rad]")
    parser.add_argument("--sweeps", type=int, default=1, help="up-and-down cycles")
    parser.add_argument(
        "--stale-ms",
        type=float,
        default=100.0,
        help="stop if no fresh sample for this long [ms] (default: %(default)s)",
    )
    parser.add_argument(
        "--emulator-gear-friction",
        type=float,
        default=0.25,
        metavar="NM",
        help="true gear friction of the emulated dummy [N·m]",
    )
    parser.add_argument(
        "--emulator-joint-zero",
        type=float,
        default=0.05,
        metavar="RAD",
        help="true joint zero of the emulated dummy [rad]",
    )


def _device(args: argparse.Namespace, profile_path: Path) -> Device:
    try:
        spec = parse_device_spec(args.device)
    except ValueError as error:
        raise CliError(f"--device: {error}") from None
    profile = load_profile(profile_path)
    truth = KneeTruth(
        gear_friction=args.emulator_gear_friction,
        joint_zero=args.emulator_joint_zero,
        link_free=True,
    )
    if spec.kind == "emulator":
        return EmulatedSerialDevice(profile, truth=truth)
    if spec.kind == "sim":
        return SimulatedDevice(profile, truth=truth)
    return open_device(args.device, profile)


def run(args: argparse.Namespace) -> int:
    if not args.speed > 0 or args.sweeps < 1:
        raise CliError("--speed must be > 0 rad/s and --sweeps ≥ 1")
    try:
        profile = load_profile(args.profile)
        device = _device(args, args.profile)
    except ProfileError as error:
        raise CliError(str(error)) from None
    out = args.out or args.profile.with_name(f"{args.profile.stem}_calibrated.toml")
    plan = SweepPlan(
        low=args.low, high=args.high, speed=args.speed, sweeps=args.sweeps, stale_ms=args.stale_ms
    )
    try:
        device.open()
    except (DeviceError, ProfileError) as error:
        raise CliError(str(error)) from None
    try:
        result = calibrate(device, profile, plan)
    except CalibrationError as error:
        raise CliError(str(error)) from None
    finally:
        device.close()
    updated = result.updated(profile)
    header = (
        f"Calibrated by `crepitus calibrate --device {args.device}` from {args.profile.name}:\n"
        f"joint zero offset {result.zero_offset:+.5f} rad, gear friction "
        f"{result.gear_friction:.4f} N·m, fit residual {result.residual_rms:.4f} N·m "
        f"over {result.samples} samples."
    )
    try:
        out.write_text(dump_profile(updated, header), encoding="utf-8")
    except OSError as error:
        raise CliError(f"cannot write {out}: {error.strerror}") from None
    print(
        json.dumps(
            {
                "profile": str(out),
                "joint_zero": updated.joint_zero,
                "zero_offset": result.zero_offset,
                "gear_friction": updated.gear_friction,
                "gravity_torque": result.gravity_torque,
                "residual_rms": result.residual_rms,
                "samples": result.samples,
            }
        )
    )
    return 0
