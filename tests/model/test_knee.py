"""The simulated dummy's physics: leg, cuffs, gear friction, current loop, encoder."""

from __future__ import annotations

import math

import pytest

from backend.model.drive import ConstantVelocity, Sinusoid, VirtualHand
from backend.model.knee import KneeConfig, KneePlant


def test_leg_left_alone_settles_at_rest_angle() -> None:
    plant = KneePlant(KneeConfig(gear_friction=0.0), None, initial_angle=1.0)
    for _ in range(20000):
        plant.step(0.0, 1e-3)
    assert plant.leg_angle == pytest.approx(0.6, abs=1e-3)


def test_gear_friction_holds_a_weak_spring() -> None:
    """Passive stiffness 1 N·m/rad × 0.1 rad is below the 0.2 N·m gear friction: it sticks."""
    plant = KneePlant(KneeConfig(), None, initial_angle=0.7)
    for _ in range(5000):
        plant.step(0.0, 1e-3)
    assert abs(plant.leg_angle - 0.6) > 0.05


def test_gravity_pulls_the_leg_down() -> None:
    config = KneeConfig(gravity_torque=5.0, leg_stiffness=0.0, gear_friction=0.0)
    plant = KneePlant(config, None, initial_angle=0.5)
    for _ in range(200):
        plant.step(0.0, 1e-3)
    assert plant.leg_angle < 0.5 and plant.leg_velocity < 0


def test_current_loop_is_a_first_order_lag() -> None:
    config = KneeConfig(current_bandwidth_hz=100.0)
    plant = KneePlant(config, ConstantVelocity(0.0))
    tau = 1 / (2 * math.pi * 100.0)
    plant.step(1.0, tau)
    assert plant.motor_current == pytest.approx(1 - math.exp(-1), rel=1e-3)
    for _ in range(100):
        plant.step(1.0, tau)
    assert plant.motor_current == pytest.approx(1.0, rel=1e-6)
    assert plant.motor_torque == pytest.approx(config.joint_torque_per_amp)


def test_current_is_limited_and_nan_means_zero() -> None:
    plant = KneePlant(KneeConfig(current_limit=2.0), ConstantVelocity(0.0))
    for _ in range(50):
        plant.step(10.0, 1e-3)
    assert plant.motor_current == pytest.approx(2.0, rel=1e-6)
    for _ in range(50):
        plant.step(math.nan, 1e-3)
    assert abs(plant.motor_current) < 1e-6


def test_encoder_quantizes_to_counts_per_rev_times_gear() -> None:
    config = KneeConfig(encoder_counts_per_rev=2000, gear_ratio=86.0)
    plant = KneePlant(config, ConstantVelocity(velocity=0.0, start_angle=2 * math.pi))
    assert plant.encoder_count == 2000 * 86
    near_zero = ConstantVelocity(velocity=0.0, start_angle=0.4 / config.counts_per_radian)
    plant = KneePlant(config, near_zero)
    assert plant.encoder_count == 0


def test_prescribed_mode_follows_the_trajectory_exactly() -> None:
    motion = Sinusoid(amplitude=0.5, frequency=1.0)
    plant = KneePlant(KneeConfig(), motion)
    for _ in range(123):
        plant.step(3.0, 1e-3)  # the motor cannot push a prescribed shaft
    assert plant.link_angle == pytest.approx(motion.kinematics(0.123)[0], abs=1e-12)
    assert plant.link_velocity == pytest.approx(motion.kinematics(0.123)[1], abs=1e-12)


def test_hand_moves_the_leg_through_the_cuff() -> None:
    config = KneeConfig(cuff_stiffness=60.0, cuff_damping=1.0)
    plant = KneePlant(config, VirtualHand())
    lags = []
    for _ in range(3000):
        plant.step(0.0, 1e-3)
        lags.append(plant.leg_angle - plant.link_angle)
    assert max(abs(x) for x in lags) > 1e-4  # the cuff is compliant
    assert plant.leg_angle == pytest.approx(
        VirtualHand().reference.kinematics(plant.time)[0], abs=0.15
    )


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 1e-2, 5e-2])
def test_any_period_is_stable(dt: float) -> None:
    plant = KneePlant(KneeConfig(cuff_stiffness=80.0), VirtualHand())
    for _ in range(round(2.0 / dt)):
        plant.step(0.5, dt)
        assert math.isfinite(plant.leg_angle) and abs(plant.link_velocity) < 50


def test_bad_config_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"KneeConfig.leg_inertia must be > 0 kg·m²"):
        KneeConfig(leg_inertia=0.0)
    with pytest.raises(ValueError, match=r"KneeConfig.encoder_counts_per_rev"):
        KneeConfig(encoder_counts_per_rev=0)
    with pytest.raises(ValueError, match=r"KneeConfig.cuff_stiffness must be > 0"):
        KneeConfig(cuff_stiffness=-1.0)
