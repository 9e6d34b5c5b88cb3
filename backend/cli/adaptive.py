"""``crepitus adaptive simulate``: the offline check of an adaptive design (issue 14).

    crepitus adaptive simulate --experiment FILE --surface SURFACE.csv --noise-sd 0.3 \\
        --sessions 200 --seed 1 [--trials N] --out result.json
    crepitus adaptive simulate --experiment FILE --observer threshold=0.05,slope=3.5 \\
        --sessions 200 --seed 1 --out result.json

The design is checked against the device first: the torque limit comes from the device profile
(``--profile``), the passivity bound b > k_r·T/2 from ``--period`` and ``--damping``. The default
damping, 0.3 N·m·s/rad, is the relaxed leg's passive damping of the simulated dummy
(``KneeConfig.leg_damping``), the leg being strapped to the link during a trial.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from backend.cli import CliError
from backend.hardware.profile import DEFAULT_PROFILE_PATH, ProfileError, load_profile
from backend.model.knee import KneeConfig
from backend.study.errors import DesignError

if TYPE_CHECKING:
    from backend.study.adaptive.schema import OptimizeSpec, ThresholdSpec

NAME = "adaptive"
HELP = "Adaptive designs (optimize, threshold): simulate sessions offline."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", required=True, parser_class=type(parser))
    sim = actions.add_parser(
        "simulate", help="simulate sessions against a known surface or observer"
    )
    sim.add_argument("--experiment", type=Path, required=True, help="adaptive design TOML")
    sim.add_argument("--surface", type=Path, help="SURFACE.csv (optimize designs)")
    sim.add_argument(
        "--observer", help="threshold=ALPHA,slope=BETA[,lapse=L] (threshold designs)"
    )
    sim.add_argument("--noise-sd", type=float, default=0.3, help="rating noise SD (optimize)")
    sim.add_argument("--sessions", type=int, default=200, help="simulated sessions")
    sim.add_argument("--seed", type=int, default=1, help="seed of the simulation")
    sim.add_argument("--trials", type=int, help="override the design's budget")
    sim.add_argument("--out", type=Path, required=True, help="result.json to write")
    sim.add_argument("--profile", type=Path, default=DEFAULT_PROFILE_PATH,
                     help="device profile for the torque limit")
    sim.add_argument("--period", type=float, default=0.001, help="control period T [s]")
    sim.add_argument("--damping", type=float, default=KneeConfig().leg_damping,
                     help="physical damping b [N·m·s/rad] for the passivity bound")
    export = actions.add_parser(
        "export", help="write the adaptive sessions of a data folder as NAME.adaptive.json"
    )
    export.add_argument("--data", type=Path, required=True, help="data folder or database")
    export.add_argument("--out", type=Path, required=True, help="the .adaptive.json to write")


def observer_values(text: str) -> tuple[float, float, float]:
    """The threshold, slope and lapse of ``--observer``, checked, without importing the
    simulation (seconds of scikit-learn and questplus); raises CliError with one line."""
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, raw = item.partition("=")
        if not sep or key not in ("threshold", "slope", "lapse"):
            raise CliError(
                f"--observer: {item!r} is not threshold=…, slope=… or lapse=… "
                "(e.g. threshold=0.05,slope=3.5)"
            )
        try:
            values[key] = float(raw)
        except ValueError:
            raise CliError(f"--observer: {key}={raw!r} is not a number") from None
    if "threshold" not in values or "slope" not in values:
        raise CliError("--observer needs threshold=… and slope=… (e.g. threshold=0.05,slope=3.5)")
    if not (values["threshold"] > 0 and values["slope"] > 0):
        raise CliError("--observer: threshold and slope must be > 0")
    lapse = values.get("lapse", 0.0)
    if not 0 <= lapse < 0.5:
        raise CliError("--observer: lapse must be in [0, 0.5)")
    return values["threshold"], values["slope"], lapse


def run(args: argparse.Namespace) -> int:
    if args.action == "export":
        return _export(args)
    return _simulate(args)


def _export(args: argparse.Namespace) -> int:
    """The data folder's adaptive sessions as one export document (never overwrites)."""
    from backend.store.public import read_adaptive
    from backend.study.adaptive.export import SUFFIX, document

    out: Path = args.out
    if not out.name.endswith(SUFFIX):
        raise CliError(f"--out must end with {SUFFIX} (crepitus analyze recognises it by it)")
    if out.exists():
        raise CliError(f"--out {out} exists; choose a new name (exports are never overwritten)")
    try:
        records = read_adaptive(args.data)
    except FileNotFoundError as error:
        raise CliError(str(error)) from None
    try:
        out.write_text(json.dumps(document(records), indent=1) + "\n", encoding="utf-8")
    except OSError as error:
        raise CliError(f"cannot write {out}: {error}") from None
    print(f"wrote {out}: {len(records)} adaptive session(s)")
    return 0


def _checked_spec(args: argparse.Namespace) -> OptimizeSpec | ThresholdSpec:
    """The design of ``--experiment`` with ``--trials`` applied, and the numeric arguments,
    checked against the device; raises CliError with one line."""
    from pydantic import ValidationError

    from backend.study.adaptive.schema import DeviceLimits, load_adaptive

    if args.sessions < 1:
        raise CliError(f"--sessions must be ≥ 1, got {args.sessions}")
    if not (math.isfinite(args.noise_sd) and args.noise_sd >= 0):
        raise CliError(f"--noise-sd must be a finite number ≥ 0, got {args.noise_sd}")
    try:
        profile = load_profile(args.profile)
        limits = DeviceLimits(profile.torque_limit, args.period, args.damping)
    except (ProfileError, ValueError) as error:
        raise CliError(str(error)) from None
    try:
        spec = load_adaptive(args.experiment, limits)
        if args.trials is not None:
            spec = type(spec).model_validate({**spec.model_dump(), "budget": args.trials})
    except DesignError as error:
        raise CliError(str(error)) from None
    except ValidationError as error:
        first = error.errors(include_url=False)[0]
        raise CliError(f"--trials: {first['msg'].removeprefix('Value error, ')}") from None
    return spec


def _simulate(args: argparse.Namespace) -> int:
    # Imported here: every crepitus command imports this module at start, and scikit-learn,
    # questplus and xarray take seconds to import: the simulation is imported only once the
    # arguments and the design are checked, so that bad input is told at once.
    from backend.study.adaptive.schema import OptimizeSpec

    spec = _checked_spec(args)
    if isinstance(spec, OptimizeSpec):
        if args.surface is None or args.observer is not None:
            raise CliError(
                f"{args.experiment} is an optimize design: give --surface, not --observer"
            )
        from backend.study.adaptive.surface import load_surface

        try:
            surface = load_surface(args.surface, tuple(spec.parameters))
            from backend.study.adaptive.simulate import simulate_optimize

            result = simulate_optimize(spec, surface, args.noise_sd, args.sessions, args.seed)
        except (DesignError, ValueError) as error:
            raise CliError(str(error)) from None
        summary = (
            f"median regret {result['median_regret']:.3f} in {result['trials_per_session']} "
            f"trials; grid baseline {result['baseline_grid_median_regret']:.3f} in "
            f"{result['baseline_grid_trials']}"
        )
    else:
        if args.observer is None or args.surface is not None:
            raise CliError(
                f"{args.experiment} is a threshold design: give --observer, not --surface"
            )
        observer = observer_values(args.observer)
        from backend.study.adaptive.simulate import Observer, simulate_threshold

        result = simulate_threshold(spec, Observer(*observer), args.sessions, args.seed)
        summary = f"median threshold error {result['median_threshold_error']:.1%}"
    try:
        args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    except OSError as error:
        raise CliError(f"cannot write {args.out}: {error}") from None
    recovered = result["recovered"]
    print(f"wrote {args.out}: {args.sessions} sessions, recovered {recovered:.0%}, {summary}")
    return 0
