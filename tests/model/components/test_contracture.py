"""contracture: the motion stops near the limit angle, with the chosen end-feel."""

from __future__ import annotations

import numpy as np
import pytest

from backend.model import render
from backend.model.actuator import ActuatorChain, TorqueSaturation
from backend.model.components import RE35_LIMITS, ComponentError
from backend.model.components.contracture import ContractureParams, torque
from backend.model.drive import Sinusoid, VirtualHand
from backend.model.simulation import simulate
from backend.study.presets import load_preset
from tests.model.components.helpers import one, run, sine

LIMIT = 1.2
# A therapist's hand that would take the knee slowly (end-feel is judged with slow
# overpressure) to 1.4 rad, 0.2 rad past the limit; it meets the limit at about 0.3 rad/s.
HAND = VirtualHand(reference=Sinusoid(amplitude=0.6, frequency=0.1, center=0.8))
CHAIN = ActuatorChain(saturation=TorqueSaturation(limit=RE35_LIMITS.torque_limit))


def overshoot(end_feel: str | None, dt: float) -> float:
    """How far past the limit the hand gets the knee [rad] (through the whole simulated loop)."""
    if end_feel is None:
        model = render.from_stick_slip(render.StickSlipParams(1e-3, 10.0, 0.0, 1e-3))
    else:
        model = one("c", "contracture", ContractureParams(limit_angle=LIMIT, end_feel=end_feel))
    trace = simulate(model, HAND, duration=4.0, dt=dt, actuator=CHAIN)
    return float(trace.columns["phi"].max()) - LIMIT


def test_contracture_stops_the_hand_near_its_limit_with_its_end_feel(dt: float) -> None:
    free = overshoot(None, dt)
    soft, firm, hard = (overshoot(feel, dt) for feel in ("soft", "firm", "hard"))
    assert free > 0.1  # the leg's own stiffness and the gear keep it a little short of 0.2
    assert free > soft > firm > hard > 0.0
    assert hard < 0.05 and firm < 0.15


@pytest.mark.parametrize("end_feel", ["soft", "firm", "hard"])
def test_end_feel_stiffens_beyond_the_limit(end_feel: str) -> None:
    params = ContractureParams(limit_angle=LIMIT, end_feel=end_feel)
    depths = np.linspace(0.0, params.travel, 50)
    curve = np.array([torque(params, LIMIT + d, 0.0) for d in depths])
    assert curve[0] == 0.0 and curve[-1] == pytest.approx(params.max_torque)
    assert np.all(np.diff(curve, 2) >= -1e-12)  # convex: it stiffens
    assert torque(params, LIMIT - 0.01, 5.0) == 0.0  # nothing inside the free range


def test_end_feels_differ_in_travel() -> None:
    travel = {feel: ContractureParams(end_feel=feel).travel for feel in ("soft", "firm", "hard")}
    assert travel["soft"] > 2 * travel["firm"] > 4 * travel["hard"]


@pytest.mark.parametrize("name", ["contracture-firm", "contracture-hard"])
def test_presets_are_passive_over_each_cycle(dt: float, name: str) -> None:
    model = load_preset(name)
    params = model.components[0].params
    center = params.limit_angle
    result = run(model, sine(0.3, 0.5, center), dt, 4.0)
    assert np.max(np.abs(result.torque)) > 1.0
    ends = [round(k * 2.0 / dt) for k in (1, 2)]
    assert np.all(np.diff(np.concatenate(([0.0], result.work()[ends]))) >= -1e-9)


def test_limit_outside_the_joint_range_is_refused() -> None:
    inside = one("c", "contracture", ContractureParams(limit_angle=2.3, end_feel="soft"))
    with pytest.raises(render.RenderModelError, match=r"limit_angle \+ travel \[rad\] must lie"):
        render.validate(inside, 1e-3)
    outside = one("c", "contracture", ContractureParams(limit_angle=-0.5, side="extension"))
    with pytest.raises(render.RenderModelError, match=r"limit_angle \[rad\] must lie inside"):
        render.validate(outside, 1e-3)
    with pytest.raises(ComponentError, match=r"end_feel must be one of 'soft', 'firm', 'hard'"):
        ContractureParams(end_feel="springy")
