"""roughness: the same grinding at the same angles for a seed, varying over the angle."""

from __future__ import annotations

import numpy as np
import pytest

from backend.model.components import ComponentError
from backend.model.components.roughness import RoughnessParams
from backend.model.params import PAPER_BEST
from tests.model.components.helpers import constant, one, run, sine


def test_profile_is_repeatable_per_seed_and_varies_with_angle() -> None:
    angles = np.linspace(-0.3, 2.3, 400)
    first = [RoughnessParams(seed=3).at(float(a)).max_static_torque for a in angles]
    again = [RoughnessParams(seed=3).at(float(a)).max_static_torque for a in angles]
    other = [RoughnessParams(seed=4).at(float(a)).max_static_torque for a in angles]
    assert first == again
    assert first != other
    assert np.ptp(first) > 0.5 * 0.4 * 0.8  # depth 0.4 of T_smax = 0.8 N·m, peak to peak
    assert all(0.8 * 0.6 - 1e-12 <= t <= 0.8 * 1.4 + 1e-12 for t in first)


def test_same_seed_same_torque_at_the_same_angles(dt: float) -> None:
    model = one("roughness", "roughness", RoughnessParams(seed=11, depth=0.6))
    a = run(model, sine(0.7, 0.25, 1.0), dt, 4.0)
    b = run(model, sine(0.7, 0.25, 1.0), dt, 4.0)
    assert np.array_equal(a.torque, b.torque)


def test_each_stick_breaks_at_the_local_static_torque(dt: float) -> None:
    """Every slip onset happens where k_r·θ reached T_smax(φ) of the profile at that angle."""
    params = RoughnessParams(seed=5, depth=0.6, grains_per_radian=4.0)
    v = 0.5
    result = run(one("roughness", "roughness", params), constant(v, 0.1), dt, 3.0)
    onsets = np.flatnonzero((result.phase[:-1] == 1) & (result.phase[1:] == 0))
    assert len(onsets) > 20
    peaks = result.torque[onsets]  # the last stick sample before each slip
    local = np.array([params.at(float(result.phi[i])).max_static_torque for i in onsets])
    # Within one step's loading k_r·v·dt (and the table's spacing) of the local limit.
    assert np.allclose(peaks, local, atol=params.model.rotary_stiffness * v * dt + 0.01)
    assert np.ptp(peaks) > 0.3  # the grinding varies along the range


def test_depth_that_would_put_t_smax_below_t_k_is_refused() -> None:
    with pytest.raises(ComponentError, match=r"roughness: depth \[1\] must be < 1 − T_k/T_smax"):
        RoughnessParams(model=PAPER_BEST, depth=0.9)
    RoughnessParams(model=PAPER_BEST, depth=0.9, modulate_kinetic=True)
    with pytest.raises(ComponentError, match=r"grains_per_radian \[cycles/rad\] must be in"):
        RoughnessParams(grains_per_radian=0.0)
    with pytest.raises(ComponentError, match=r"seed must be an integer ≥ 0"):
        RoughnessParams(seed=-1)
