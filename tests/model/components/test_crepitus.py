"""crepitus: the paper's model, exactly, or gated to a window of angle and a direction."""

from __future__ import annotations

import numpy as np
import pytest

from backend.model import render, stick_slip
from backend.model.components import ComponentError
from backend.model.components.crepitus import CrepitusParams, window_weight
from backend.model.params import PAPER_BEST, PAPER_REFERENCE, StickSlipParams
from tests.model.components.helpers import one, run, sine


def test_one_component_model_is_the_paper_model_bit_for_bit(dt: float) -> None:
    model = render.from_stick_slip(PAPER_BEST)
    motion = sine(0.6, 0.7, 0.3)
    state = render.initial_state(model, *motion(0.0)[:2])
    reference = stick_slip.initial_state(*motion(0.0)[:2])
    for i in range(1, round(2.0 / dt)):
        phi, v, a = motion(i * dt)
        state, torque = render.step(model, state, phi, v, a, dt)
        reference, expected = stick_slip.step(PAPER_BEST, reference, phi, v, a, dt)
        assert torque == expected
        assert state.torques == (expected,)
    assert render.theta_phase(model, state) == (reference.theta, int(reference.phase))


@pytest.mark.parametrize("direction", ["flexion", "extension"])
def test_acts_only_inside_its_window_and_direction(dt: float, direction: str) -> None:
    params = CrepitusParams(window=(0.5, 1.3), taper=0.1, direction=direction)
    # 0.8 rad at 0.25 Hz: up to 1.3 rad/s, a brisk examination (the paper's Fig. 6: ~1 rad/s).
    result = run(one("crepitus", "crepitus", params), sine(0.8, 0.25, 0.9), dt, 8.0)
    sign = 1 if direction == "flexion" else -1
    outside = (result.phi <= 0.5) | (result.phi >= 1.3) | (sign * result.phi_dot <= 0)
    assert np.all(result.torque[outside] == 0.0)
    inside = ~outside & (result.phi > 0.65) & (result.phi < 1.15) & (sign * result.phi_dot > 0.1)
    assert np.max(np.abs(result.torque[inside])) > 0.7  # the paper's T_smax = 0.8 N·m is felt
    assert np.mean(result.phase[inside] == 0) > 0.1  # and it slips there


def test_no_torque_step_at_the_window_edges(dt: float) -> None:
    params = CrepitusParams(window=(0.5, 1.3), taper=0.1)
    result = run(one("crepitus", "crepitus", params), sine(0.8, 0.5, 0.9), dt, 4.0)
    weights = np.array([window_weight(params, float(phi)) for phi in result.phi])
    # |T| never exceeds T_smax times the taper, which is continuous and 0 at the edges.
    assert np.all(np.abs(result.torque) <= PAPER_BEST.max_static_torque * weights + 1e-12)
    near_edges = (np.abs(result.phi - 0.5) < 0.01) | (np.abs(result.phi - 1.3) < 0.01)
    assert np.max(np.abs(result.torque[near_edges])) < 0.05


def test_separate_parameters_per_direction(dt: float) -> None:
    weak = StickSlipParams(0.0025, 100.0, 0.05, 0.4)
    params = CrepitusParams(model=PAPER_BEST, extension=weak)
    result = run(one("crepitus", "crepitus", params), sine(0.6, 0.25), dt, 8.0)
    flexing = result.phi_dot > 0.2
    extending = result.phi_dot < -0.2
    assert np.max(np.abs(result.torque[flexing])) == pytest.approx(0.8, abs=0.02)
    assert np.max(np.abs(result.torque[extending])) == pytest.approx(0.4, abs=0.02)


@pytest.mark.parametrize(
    "params",
    [
        CrepitusParams(window=(0.5, 1.3), direction="flexion"),
        CrepitusParams(model=PAPER_REFERENCE, window=(0.0, 0.8), taper=0.3),
        CrepitusParams(extension=PAPER_REFERENCE),
    ],
)
def test_gated_crepitus_is_passive_over_every_cycle(dt: float, params: CrepitusParams) -> None:
    result = run(one("crepitus", "crepitus", params), sine(0.8, 0.5, 0.6), dt, 6.0)
    work = result.work()
    cycle_ends = [round(k * 2.0 / dt) for k in (1, 2, 3)]
    assert all(work[i] > 0.0 for i in cycle_ends)
    assert np.all(np.diff(work[cycle_ends]) > 0.0)  # each cycle takes energy from the wearer


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": (1.0, 0.5)}, r"window\[1\] \(φ_hi\) \[rad\] must be > φ_lo"),
        ({"window": (0.5, 0.6), "taper": 0.1}, r"taper \[rad\] must be ≤ half the window"),
        ({"direction": "up"}, r"direction must be one of 'both', 'flexion', 'extension'"),
        ({"taper": 0.0}, r"taper \[rad\] must be > 0"),
        ({"extension": PAPER_BEST, "direction": "flexion"}, r"extension parameters need"),
    ],
)
def test_bad_parameters_name_the_field(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ComponentError, match=message):
        CrepitusParams(**kwargs)  # type: ignore[arg-type]


def test_toml_symbols_errors_name_the_symbol() -> None:
    expected = r"component 1 \(crepitus\): crepitus: T_k \(kinetic_torque\) must be < T_smax"
    with pytest.raises(render.RenderModelError, match=expected):
        render.from_toml('[[component]]\nkind = "crepitus"\nT_k = 0.9\n')
