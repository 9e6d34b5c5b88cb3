"""Gear-friction compensation, saturation and torque-to-current conversion."""

from __future__ import annotations

import itertools
import math

import pytest

from backend.model.actuator import (
    ActuatorChain,
    GearFrictionCompensation,
    TorqueSaturation,
    TorqueToCurrent,
)


def test_compensation_is_full_at_speed_and_smooth_through_zero() -> None:
    comp = GearFrictionCompensation(friction_torque=0.2, gain=1.0, smoothing_velocity=0.05)
    assert comp.torque(1.0) == pytest.approx(0.2, rel=1e-6)
    assert comp.torque(-1.0) == pytest.approx(-0.2, rel=1e-6)
    assert comp.torque(0.0) == 0.0
    # Continuous: a tiny velocity gives a tiny torque, with a bounded slope F/v_s.
    velocities = [i * 1e-4 for i in range(-1000, 1001)]
    torques = [comp.torque(v) for v in velocities]
    slopes = [(b - a) / 1e-4 for a, b in itertools.pairwise(torques)]
    assert max(slopes) <= 0.2 / 0.05 + 1e-9


def test_compensation_gain_below_one_leaves_damping() -> None:
    full = GearFrictionCompensation(gain=1.0)
    partial = GearFrictionCompensation(gain=0.6)
    assert partial.torque(2.0) == pytest.approx(0.6 * full.torque(2.0))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"gain": 1.2}, "gain"),
        ({"gain": -0.1}, "gain"),
        ({"friction_torque": -1}, "friction_torque"),
        ({"smoothing_velocity": 0.0}, "smoothing_velocity"),
        ({"gain": math.nan}, "gain"),
    ],
)
def test_compensation_rejects_bad_settings(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        GearFrictionCompensation(**kwargs)


def test_saturation_clamps_and_zeroes_nan() -> None:
    sat = TorqueSaturation(limit=1.0)
    assert sat.apply(0.5) == 0.5
    assert sat.apply(3.0) == 1.0
    assert sat.apply(-3.0) == -1.0
    assert sat.apply(math.inf) == 1.0
    assert sat.apply(math.nan) == 0.0
    with pytest.raises(ValueError, match="limit must be > 0 N·m"):
        TorqueSaturation(limit=0.0)


def test_torque_to_current_through_the_gear() -> None:
    conv = TorqueToCurrent(gear_ratio=86.0, torque_constant=0.0302, efficiency=0.72)
    current = conv.current(1.0)
    assert current == pytest.approx(1.0 / (86.0 * 0.0302 * 0.72))
    assert conv.torque(current) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="efficiency must be in"):
        TorqueToCurrent(efficiency=1.5)


def test_chain_opposes_the_presented_torque_and_adds_compensation() -> None:
    chain = ActuatorChain(
        compensation=GearFrictionCompensation(friction_torque=0.2, gain=1.0),
        saturation=TorqueSaturation(limit=5.0),
        conversion=TorqueToCurrent(gear_ratio=10.0, torque_constant=0.1, efficiency=1.0),
    )
    # Moving forward at speed: the model resists with 0.5 N·m; the motor also cancels 0.2 N·m.
    assert chain.joint_torque(0.5, 2.0) == pytest.approx(-0.5 + 0.2, rel=1e-6)
    assert chain.current(0.5, 2.0) == pytest.approx((-0.5 + 0.2) / 1.0, rel=1e-6)
    assert chain.joint_torque(100.0, 0.0) == -5.0
    assert chain.current(math.nan, 0.0) == 0.0


def test_fast_current_path_equals_the_composed_stages() -> None:
    chain = ActuatorChain()
    for torque in (-2.0, -0.8, -0.1, 0.0, 0.3, 0.8, 5.0):
        for velocity in (-3.0, -0.01, 0.0, 0.02, 1.0):
            composed = chain.conversion.current(
                chain.saturation.apply(-torque + chain.compensation.torque(velocity))
            )
            assert chain.current(torque, velocity) == pytest.approx(composed, rel=1e-12)
