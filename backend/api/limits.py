"""Experiment parameters against what the device can present.

A level the dummy cannot deliver would be clamped by the current limit, and the trial's
recording would claim a torque the wearer never felt. So every experiment's torque levels
(T_k and T_smax, N·m: the largest torques the stick-slip model presents) must stay within the
profile's joint torque limit, ``current_limit × torque_constant × gear_ratio × gear_efficiency``
(:attr:`backend.hardware.profile.DeviceProfile.torque_limit`), checked when a session is
created and when the server starts.
"""

from __future__ import annotations

from backend.model import render
from backend.model.components import DeviceLimits
from backend.model.render import RenderModelError
from backend.study.design import ExperimentDesign
from backend.study.snapshots import ExperimentSummary

#: The parameters that are torques the device must produce [N·m].
TORQUE_SYMBOLS = ("T_k", "T_smax")


def torque_problem(summary: ExperimentSummary, limit_nm: float) -> str | None:
    """Why ``summary`` asks for more torque than ``limit_nm`` [N·m], naming the field; or None."""
    for symbol in TORQUE_SYMBOLS:
        for section, values in (
            ("factors", summary.factors.get(symbol, ())),
            ("fixed", (summary.fixed[symbol],) if symbol in summary.fixed else ()),
        ):
            beyond = [v for v in values if abs(v) > limit_nm]
            if beyond:
                return (
                    f"{section}.{symbol}: {max(beyond, key=abs):g} N·m is more than the device "
                    f"can present; its torque limit is {limit_nm:.3g} N·m (current_limit × "
                    "torque_constant × gear_ratio × gear_efficiency of the device profile); "
                    f"accepted: levels of at most {limit_nm:.3g} N·m"
                )
    return None


def model_problem(design: ExperimentDesign, limits: DeviceLimits, period_s: float) -> str | None:
    """Why a render-model design cannot be presented by this device at the loop period
    ``period_s`` [s] (its torque, joint range, bandwidth or the passivity bound), naming the
    combination (or case), the component and the parameter; or None. Crepitus-only designs of
    bare symbols are checked by :func:`torque_problem`."""
    if design.spec.crepitus_only and not design.spec.cases:
        return None
    for index, model in enumerate(design.models):
        try:
            render.validate(model, period_s, limits)
        except RenderModelError as error:
            levels = design.levels[index] if index < len(design.levels) else {}
            shown = ", ".join(f"{name}={value}" for name, value in levels.items())
            if design.spec.cases:
                where = f"case {design.spec.cases[index].id!r}"
            else:
                where = f"combination ({shown})" if shown else f"model {index + 1}"
            return f"{where} cannot be rendered on this device at {1 / period_s:g} Hz: {error}"
    return None
