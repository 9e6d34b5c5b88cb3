"""``crepitus simulate``: run the crepitus rendering offline and write its trace.

    crepitus simulate [--params T_k=0.1,T_smax=0.8,J=0.0025,k_r=100 | --model FILE.toml |
        --preset NAME] --drive constant|sine|hand [--velocity 1.0] \\
        [--amplitude 0.6 --frequency 0.5 --center 0.0] --duration 5 --dt 0.001 \\
        --out trace.csv [--plot trace.png]

``--params`` renders the paper's crepitus; ``--model`` and ``--preset`` a render model of
symptom components (docs/model.md), validated against the RE35 dummy's limits at ``--dt``. The
CSV has the trace columns (``torque`` is the sum) and one ``torque_<component>`` column each.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from backend.cli import CliError
from backend.model.actuator import ActuatorChain, TorqueSaturation
from backend.model.components import RE35_LIMITS
from backend.model.drive import ConstantVelocity, Sinusoid, Trajectory, VirtualHand
from backend.model.params import PAPER_BEST, SYMBOLS, StickSlipParams
from backend.model.presets import load_model, load_preset, preset_names
from backend.model.render import RenderModel, RenderModelError, validate
from backend.model.simulation import TRACE_COLUMNS, Trace, simulate

NAME = "simulate"
HELP = "Simulate the crepitus rendering (prescribed motion or virtual hand) and write a trace CSV."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    best = ",".join(f"{k}={v:g}" for k, v in PAPER_BEST.as_symbols().items())
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--params",
        help=f"model parameters as SYMBOL=VALUE pairs, symbols {', '.join(SYMBOLS)} "
        f"(default: the paper's best, {best})",
    )
    source.add_argument(
        "--model", type=Path, help="a render model: a TOML file of [[component]] tables"
    )
    source.add_argument(
        "--preset", help=f"a named render model from presets/ ({', '.join(preset_names())})"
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
    parser.add_argument(
        "--center",
        type=float,
        help="rad, centre of the motion for --drive sine (default 0) and hand (default 0.6)",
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


def load_rendering(args: argparse.Namespace) -> StickSlipParams | RenderModel:
    """The paper's parameters (``--params``) or a render model (``--model``/``--preset``),
    validated at ``--dt``; raises CliError with one line."""
    if args.model is None and args.preset is None:
        return parse_params(args.params or "")
    option = "--model" if args.model is not None else "--preset"
    try:
        model = load_model(args.model) if args.model is not None else load_preset(args.preset)
        validate(model, args.dt, RE35_LIMITS)
    except RenderModelError as error:
        raise CliError(f"{option}: {error}") from None
    return model


def run(args: argparse.Namespace) -> int:
    _finite("duration", args.duration)
    _finite("dt", args.dt)
    _finite("velocity", args.velocity, positive=False)
    _finite("amplitude", args.amplitude)
    _finite("frequency", args.frequency)
    if args.center is not None:
        _finite("center", args.center, positive=False)
    if args.dt > args.duration:
        raise CliError(f"--dt ({args.dt} s) must not exceed --duration ({args.duration} s)")
    if args.duration / args.dt > 5e7:
        raise CliError("--duration/--dt asks for more than 50 million steps; use a larger --dt")
    params = load_rendering(args)
    drive: VirtualHand | Trajectory
    if args.drive == "constant":
        drive = ConstantVelocity(velocity=args.velocity)
    elif args.drive == "sine":
        center = 0.0 if args.center is None else args.center
        drive = Sinusoid(amplitude=args.amplitude, frequency=args.frequency, center=center)
    else:
        center = 0.6 if args.center is None else args.center
        drive = VirtualHand(
            reference=Sinusoid(amplitude=args.amplitude, frequency=args.frequency, center=center)
        )
    if args.renderer == "firmware":
        trace = _firmware_trace(params, drive, args.duration, args.dt)
    elif isinstance(params, RenderModel):
        # The device's own torque limit (profiles/re35_dummy.toml), which the model is
        # validated against, rather than the chain's conservative 1.5 N·m default.
        chain = ActuatorChain(saturation=TorqueSaturation(limit=RE35_LIMITS.torque_limit))
        trace = simulate(params, drive, duration=args.duration, dt=args.dt, actuator=chain)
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


def _firmware_trace(
    params: StickSlipParams | RenderModel,
    drive: VirtualHand | Trajectory,
    duration: float,
    dt: float,
) -> Trace:
    """The trace rendered by the C firmware core (``--renderer firmware``): the paper model,
    or a render model through the firmware's symptom library."""
    from backend.hardware.firmware_components import (
        FirmwareModelRefused,
        simulate_firmware_model,
    )
    from backend.hardware.firmware_core import FirmwareLibraryError, simulate_firmware

    try:
        if isinstance(params, RenderModel):
            # The device's own torque limit, as for the Python renderer of a model.
            chain = ActuatorChain(saturation=TorqueSaturation(limit=RE35_LIMITS.torque_limit))
            return simulate_firmware_model(params, drive, duration, dt, actuator=chain)
        return simulate_firmware(params, drive, duration=duration, dt=dt)
    except (FirmwareLibraryError, FirmwareModelRefused) as error:
        raise CliError(str(error)) from None


def write_trace_csv(trace: Trace, path: Path) -> None:
    """Write the trace with a header row; ``phase`` as the words ``stick``/``slip``.

    After the trace columns comes one ``torque_<component>`` column per component [N·m]; the
    paper-model path is the one-component case, ``torque_crepitus``.
    """
    extra = trace.component_columns or ("torque_crepitus",)
    header = (*TRACE_COLUMNS, *extra)
    columns = [trace.columns[name] for name in TRACE_COLUMNS]
    if trace.component_columns:
        columns += [trace.columns[name] for name in extra]
    else:
        columns.append(trace.columns["torque"])
    phase_index = TRACE_COLUMNS.index("phase")
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in zip(*columns, strict=True):
            cells: list[str] = [f"{value:.9g}" for value in row]
            cells[phase_index] = "stick" if row[phase_index] else "slip"
            writer.writerow(cells)


def _title(params: StickSlipParams | RenderModel, drive: str) -> str:
    """Parameters in the paper's symbols (N·m, kg·m², N·m/rad), or the components, and the
    drive."""
    if isinstance(params, RenderModel):
        return " + ".join(params.names) + f" ({drive})"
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
