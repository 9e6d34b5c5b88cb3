"""At constant shaft velocity the C core's stick-slip cycle has the period of docs/model.md."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from backend.hardware.firmware_core import CModel
from backend.model.params import StickSlipParams

T_K = (0.1, 0.15, 0.25)
T_SMAX = (0.5, 0.65, 0.8)
J = (0.0025, 0.01, 0.03)
K_R = 100.0
VELOCITY = 1.0  # rad/s


def closed_form_period(params: StickSlipParams, v: float) -> float:
    """t_slip + t_stick of docs/model.md, "The closed-form cycle at constant shaft velocity"."""
    omega = params.natural_frequency
    alpha = math.atan2(
        omega * (params.max_static_torque - params.kinetic_torque) / params.rotary_stiffness, v
    )
    t_slip = (2 * math.pi - 2 * alpha) / omega
    t_stick = 2 * (params.max_static_torque - params.kinetic_torque) / (params.rotary_stiffness * v)
    return t_slip + t_stick


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1kHz", "10kHz"])
def test_cycle_period_matches_the_closed_form_for_all_27_combinations(
    firmware_build: Path, dt: float
) -> None:
    worst = 0.0
    for t_k, t_smax, inertia in itertools.product(T_K, T_SMAX, J):
        params = StickSlipParams(inertia, K_R, t_k, t_smax)
        expected = closed_form_period(params, VELOCITY)
        steps = round(12 * expected / dt) + 10
        # φ from a per-step increment, as an encoder-fed core sees it (no float32 φ = 0.8·t·…).
        t = np.arange(1, steps + 1) * dt
        run = CModel(params).run(VELOCITY * t, np.full(steps, VELOCITY), np.zeros(steps), dt)
        sticks = [step * dt + offset for step, offset, phase in run.events if phase == 1]
        assert len(sticks) >= 8, (params, len(sticks))
        period = (sticks[-1] - sticks[1]) / (len(sticks) - 2)
        error = abs(period - expected) / expected
        worst = max(worst, error)
        assert error < 1e-3, f"{params}: period {period:.6f} s, closed form {expected:.6f} s"
    assert worst < 1e-3
