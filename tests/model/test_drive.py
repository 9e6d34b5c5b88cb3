"""Prescribed motions and the virtual therapist's hand."""

from __future__ import annotations

import math

import pytest

from backend.model.drive import ConstantVelocity, Sinusoid, VirtualHand


def test_constant_velocity_kinematics() -> None:
    assert ConstantVelocity(velocity=-2.0, start_angle=0.5).kinematics(1.5) == (-2.5, -2.0, 0.0)


def test_sinusoid_derivatives_are_consistent() -> None:
    motion = Sinusoid(amplitude=0.6, frequency=0.5, center=0.2)
    h = 1e-6
    for t in (0.0, 0.3, 1.1):
        phi, phi_dot, phi_ddot = motion.kinematics(t)
        assert (motion.kinematics(t + h)[0] - motion.kinematics(t - h)[0]) / (2 * h) == (
            pytest.approx(phi_dot, rel=1e-6, abs=1e-6)
        )
        assert (motion.kinematics(t + h)[1] - motion.kinematics(t - h)[1]) / (2 * h) == (
            pytest.approx(phi_ddot, rel=1e-5, abs=1e-5)
        )
        assert abs(phi - 0.2) <= 0.6


def test_hand_pulls_toward_reference_and_saturates() -> None:
    hand = VirtualHand(reference=ConstantVelocity(0.0, 1.0), stiffness=10.0, damping=1.0,
                       max_torque=4.0)
    assert hand.torque(0.0, 0.9, 0.0) == pytest.approx(1.0)
    assert hand.torque(0.0, 1.0, 0.5) == pytest.approx(-0.5)
    assert hand.torque(0.0, -5.0, 0.0) == 4.0


@pytest.mark.parametrize(
    "make",
    [lambda: Sinusoid(frequency=0.0), lambda: Sinusoid(amplitude=-1.0),
     lambda: ConstantVelocity(velocity=math.nan), lambda: VirtualHand(stiffness=0.0),
     lambda: VirtualHand(max_torque=-1.0)],
)
def test_bad_drive_settings_are_refused(make) -> None:
    with pytest.raises(ValueError, match="must be"):
        make()
