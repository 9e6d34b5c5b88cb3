"""spasticity: resistance grows with stretch velocity, the catch comes earlier, MAS presets rise."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.model.components import ComponentError
from backend.model.components.spasticity import SpasticityParams
from backend.study.presets import load_preset
from tests.model.components.helpers import Run, constant, one, run, sine

VELOCITIES = (0.5, 1.0, 2.0, 3.0)
#: Pei et al. 2021 ladder [N·m], MAS 0, 1, 1+, 2, 3, and the stated scaling to this dummy.
PEI_LADDER = {"mas0": 0.9, "mas1": 3.5, "mas1plus": 4.2, "mas2": 6.9, "mas3": 9.8}
SCALE = 0.25

REFLEX = SpasticityParams(
    passive_stiffness=0.2, passive_damping=0.04, threshold=2.2, velocity_sensitivity=0.3,
    reflex_stiffness=3.0, reflex_saturation=0.6,
)


def stretch(params: SpasticityParams, v: float, dt: float) -> Run:
    """The reference stretch: flexion from 0 to 2 rad at v [rad/s]."""
    return run(one("spasticity", "spasticity", params), constant(v), dt, 2.0 / v)


def test_resistance_grows_with_stretch_velocity(dt: float) -> None:
    peaks = [stretch(REFLEX, v, dt).torque.max() for v in VELOCITIES]
    assert all(b > a + 0.05 for a, b in itertools.pairwise(peaks))
    at_angle = []
    for v in VELOCITIES:
        result = stretch(REFLEX, v, dt)
        at_angle.append(np.interp(1.8, result.phi, result.torque))
    assert all(b > a for a, b in itertools.pairwise(at_angle))


def test_catch_angle_moves_earlier_with_velocity(dt: float) -> None:
    catches = []
    for v in (1.0, 2.0, 3.0, 4.0):  # all catch before the stretch ends at 2 rad
        result = stretch(REFLEX, v, dt)
        passive = REFLEX.passive_stiffness * (result.phi - REFLEX.rest_angle)
        reflex = result.torque - passive - REFLEX.passive_damping * v
        first = result.phi[1:][np.argmax(reflex[1:] > 1e-3)]  # sample 0 is the rest state
        assert first == pytest.approx(REFLEX.catch_angle(v), abs=2e-3 / 3.0 + v * dt + 1e-3)
        catches.append(first)
    assert all(b < a for a, b in itertools.pairwise(catches))


def test_peak_torque_increases_with_mas_grade_and_follows_the_scaled_ladder(dt: float) -> None:
    peaks = []
    for grade, pei in PEI_LADDER.items():
        params = load_preset(f"spasticity-{grade}").components[0].params
        peak = stretch(params, 3.0, dt).torque.max()
        assert peak == pytest.approx(SCALE * pei, rel=0.05), grade
        peaks.append(peak)
    assert all(b > a for a, b in itertools.pairwise(peaks))


def test_slow_stretch_meets_little_reflex(dt: float) -> None:
    """The velocity dependence that defines spasticity: the MAS 2 catch needs a fast stretch."""
    params = load_preset("spasticity-mas2").components[0].params
    assert stretch(params, 0.3, dt).torque.max() < 0.6 * stretch(params, 3.0, dt).torque.max()


def test_clasp_knife_releases_after_the_catch(dt: float) -> None:
    params = load_preset("spasticity-mas1").components[0].params
    assert params.clasp_knife
    result = stretch(params, 3.0, dt)
    peak_at = result.phi[np.argmax(result.torque)]
    assert params.catch_angle(3.0) < peak_at < params.release_angle + params.release_width
    assert result.torque[-1] < 0.6 * result.torque.max()


@pytest.mark.parametrize("grade", list(PEI_LADDER))
def test_every_grade_is_passive_over_each_cycle(dt: float, grade: str) -> None:
    model = load_preset(f"spasticity-{grade}")
    result = run(model, sine(1.0, 0.5, 1.1), dt, 4.0)
    work = result.work()
    ends = [round(k * 2.0 / dt) for k in (1, 2)]
    assert np.all(np.diff(np.concatenate(([0.0], work[ends]))) >= -1e-9)


def test_extension_stretch_mirrors_flexion(dt: float) -> None:
    flexion = SpasticityParams(rest_angle=0.0, threshold=1.0, reflex_stiffness=2.0)
    extension = SpasticityParams(stretch_direction="extension", rest_angle=0.0, threshold=-1.0,
                                 reflex_stiffness=2.0)
    forward = run(one("s", "spasticity", flexion), sine(1.5, 0.5), dt, 2.0)
    mirrored = run(one("s", "spasticity", extension), sine(-1.5, 0.5), dt, 2.0)
    assert np.allclose(forward.torque, -mirrored.torque, atol=1e-12)


def test_bad_values_name_the_field_and_unit() -> None:
    with pytest.raises(ComponentError, match=r"spasticity: velocity_sensitivity \[s\] must be ≥ 0"):
        SpasticityParams(velocity_sensitivity=-0.1)
    with pytest.raises(ComponentError, match=r"stretch_direction must be one of 'flexion'"):
        SpasticityParams(stretch_direction="up")
    with pytest.raises(ComponentError, match=r"release_fraction \[1\] must be in \[0, 1\]"):
        SpasticityParams(release_fraction=1.5)
