"""``crepitus simulate``: run the crepitus rendering offline and write its trace.

    crepitus simulate --params T_k=0.1,T_smax=0.8,J=0.0025,k_r=100 \\
        --drive constant|sine|hand [--velocity 1.0] [--amplitude 0.6 --frequency 0.5] \\
        --duration 5 --dt 0.001 --out trace.csv [--plot trace.png]
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from backend.cli import CliError
from backend.model.drive import ConstantVelocity, Sinusoid, Trajectory, VirtualHand
from backend.model.params import PAPER_BEST, SYMBOLS, StickSlipParams
from backend.model.simulation import TRACE_COLUMNS, Trace, simulate

NAME = "simulate"
HELP = "Simulate the crepitus rendering (prescribed motion or virtual hand) and write a trace CSV."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    best = ",".join(f"{k}={v:g}" for k, v in PAPER_BEST.as_symbols().items())
    parser.add_argument(
        "--params",
        default=best,
        help=f"model parameters as SYMBOL=VALUE pairs, symbols {', '.join(SYMBOLS)} "
        f"(default: the paper's best, {best})",
    )
    parser.add_argument(
        "--drive",
        choices=("constant", "sine", "hand"),
        default="hand",
        help="constant/sine: the shaft follows the motion exactly; hand: a virtual therapist "
        "moves the simulated knee (default: hand)",
    )
    parser.add_argument("--velocity", type=float, default=1.0, help="rad/s for --drive constant")
    parser.add_argument(
        "--amplitude", type=float, default=0.6, help="rad, for --drive sine and hand"
    )
    parser.add_argument(
        "--frequency", type=float, default=0.5, help="Hz, for --drive sine and hand"
    )
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--dt", type=float, default=0.001, help="control period in seconds")
    parser.add_argument("--out", type=Path, required=True, help="trace CSV to write")
    parser.add_argument("--plot", type=Path, help="also draw velocity and torque to this PNG")
    parser.add_argument(
        "--renderer",
        choices=("python", "firmware"),
        default="python",
        help="python: the float64 reference model; firmware: the C firmware core's float32 "
        "model through its host port, stepped at --dt (default: python)",
    )


def parse_params(text: str) -> StickSlipParams:
    """Parse ``T_k=0.1,T_smax=0.8,J=0.0025,k_r=100``; raises CliError with one line."""
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise CliError(f"--params: '{item}' is not SYMBOL=VALUE (e.g. T_k=0.1)")
        if key not in SYMBOLS:
            raise CliError(f"--params: unknown symbol '{key}' (accepted: {', '.join(SYMBOLS)})")
        if key in values:
            raise CliError(f"--params: {key} given twice")
        try:
            values[key] = float(raw)
        except ValueError:
            raise CliError(f"--params: {key}={raw!r} is not a number") from None
    merged = PAPER_BEST.as_symbols() | values
    try:
        return StickSlipParams.from_symbols(merged)
    except ValueError as error:
        raise CliError(f"--params: {error}") from None


def _finite(name: str, value: float, positive: bool = True) -> None:
    if not math.isfinite(value) or (positive and value <= 0):
        rule = "a finite number > 0" if positive else "a finite number"
        raise CliError(f"--{name} must be {rule}, got {value}")


def run(args: argparse.Namespace) -> int:
    params = parse_params(args.params)
    _finite("duration", args.duration)
    _finite("dt", args.dt)
    _finite("velocity", args.velocity, positive=False)
    _finite("amplitude", args.amplitude)
    _finite("frequency", args.frequency)
    if args.dt > args.duration:
        raise CliError(f"--dt ({args.dt} s) must not exceed --duration ({args.duration} s)")
    if args.duration / args.dt > 5e7:
        raise CliError("--duration/--dt asks for more than 50 million steps; use a larger --dt")
    drive: VirtualHand | Trajectory
    if args.drive == "constant":
        drive = ConstantVelocity(velocity=args.velocity)
    elif args.drive == "sine":
        drive = Sinusoid(amplitude=args.amplitude, frequency=args.frequency)
    else:
        drive = VirtualHand(
            reference=Sinusoid(amplitude=args.amplitude, frequency=args.frequency, center=0.6)
        )
    if args.renderer == "firmware":
        from backend.hardware.firmware_core import FirmwareLibraryError, simulate_firmware

        try:
            trace = simulate_firmware(params, drive, duration=args.duration, dt=args.dt)
        except FirmwareLibraryError as error:
            raise CliError(str(error)) from None
    else:
        trace = simulate(params, drive, duration=args.duration, dt=args.dt)
    try:
        write_trace_csv(trace, args.out)
        if args.plot is not None:
            plot_trace(trace, args.plot, title=_title(params, args.drive))
    except OSError as error:
        raise CliError(f"cannot write output: {error}") from None
    sticks = sum(1 for _, phase in trace.events if phase == 1)
    print(
        f"wrote {len(trace)} samples to {args.out} "
        f"({sticks} stick phases in {args.duration:g} s)"
    )
    return 0


def write_trace_csv(trace: Trace, path: Path) -> None:
    """Write the trace with a header row; ``phase`` as the words ``stick``/``slip``."""
    columns = [trace.columns[name] for name in TRACE_COLUMNS]
    phase_index = TRACE_COLUMNS.index("phase")
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRACE_COLUMNS)
        for row in zip(*columns, strict=True):
            cells: list[str] = [f"{value:.9g}" for value in row]
            cells[phase_index] = "stick" if row[phase_index] else "slip"
            writer.writerow(cells)


def _title(params: StickSlipParams, drive: str) -> str:
    """Parameters in the paper's symbols (N·m, kg·m², N·m/rad), and the drive."""
    symbols = params.as_symbols()
    return ", ".join(f"{k}={v:g}" for k, v in symbols.items()) + f" ({drive})"


def plot_trace(trace: Trace, path: Path, title: str) -> None:
    """Knee velocity and presented torque against time, sticking phases shaded (Figs. 6, 9).

    Drawn by the analysis package's trace figure, so simulated and stored trials look alike.
    """
    from analysis.figures import trace_figure
    from analysis.traces import Trace as FigureTrace

    columns = trace.columns
    figure_trace = FigureTrace(
        label=title,
        t=columns["t"],
        phi_dot=columns["phi_dot"],
        torque=columns["torque"],
        stick=columns["phase"] > 0.5,
    )
    path.write_bytes(trace_figure(figure_trace))
