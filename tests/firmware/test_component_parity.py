"""The firmware's float32 symptom library against the Python render model (the oracle).

Every preset of ``presets/`` and a set of single components that the presets leave out
(extension-only and two-direction crepitus, an embedded slip-transient trigger, modulated T_k,
extension-stretch spasticity, detent cogwheel, a soft end-feel) are stepped through the same
shaft motion by :func:`backend.model.render.step` (float64) and by the C core's render model
(``firmware/core/components.c`` through the host port), 10⁵ steps at 1 kHz and 10 kHz, with a
sine and a constant-speed drive. The phase of the first stick-slip object agrees except within
one step of a transition, and the torque RMS difference over all steps, of the sum and of every
component, is ≤ 1 % of the model's (the component's) peak torque.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from backend.hardware.component_encoding import FirmwareModelRefused, roughness_coefficients
from backend.hardware.firmware_components import CRenderModel
from backend.model import render
from backend.model.components.base import RE35_LIMITS
from backend.model.components.roughness import RoughnessParams
from backend.model.render import Component, RenderModel, from_toml
from backend.study.presets import load_preset, preset_names

STEPS = 100_000
CENTER, AMPLITUDE = 1.05, 1.0  # the drives sweep φ over [0.05, 2.05] rad
Arrays = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]

#: Single components the presets do not cover, as TOML.
COMPONENTS: dict[str, str] = {
    "crepitus-extension-window": """
        [[component]]
        kind = "crepitus"
        window = [0.3, 1.6]
        taper = 0.2
        direction = "extension"
        T_k = 0.15
        T_smax = 0.6
    """,
    "crepitus-two-directions": """
        [[component]]
        kind = "crepitus"
        J = 0.002
        k_r = 120.0
        T_k = 0.1
        T_smax = 0.8
        extension = { T_k = 0.05, T_smax = 0.4, J = 0.004 }
    """,
    "slip-transient-own-trigger": """
        [[component]]
        kind = "slip_transient"
        trigger = { kind = "crepitus", T_k = 0.1, T_smax = 0.7, window = [0.4, 1.8] }
        amplitude = 0.3
        decay = 0.02
        frequency = 70.0
        max_torque = 0.3
    """,
    "roughness-kinetic": """
        [[component]]
        kind = "roughness"
        grains_per_radian = 20.0
        depth = 0.7
        seed = 123
        modulate_kinetic = true
    """,
    "spasticity-extension": """
        [[component]]
        kind = "spasticity"
        stretch_direction = "extension"
        rest_angle = 1.2
        passive_stiffness = 0.3
        passive_damping = 0.05
        threshold = 0.6
        velocity_sensitivity = 0.3
        reflex_stiffness = 3.0
        reflex_saturation = 0.3
        clasp_knife = true
        release_angle = 0.4
        release_width = 0.1
        release_fraction = 0.4
    """,
    "rigidity-detents": """
        [[component]]
        kind = "rigidity"
        torque = 0.6
        presliding_stiffness = 60.0
        cogwheel = "detents"
        modulation = 0.5
        detent_pitch = 0.15
    """,
    "contracture-soft": """
        [[component]]
        kind = "contracture"
        limit_angle = 1.6
        end_feel = "soft"
        max_torque = 2.0
    """,
}


def sine(dt: float) -> Arrays:
    t = np.arange(1, STEPS + 1) * dt
    w = 2 * np.pi * 0.4
    return (
        CENTER + AMPLITUDE * np.sin(w * t),
        AMPLITUDE * w * np.cos(w * t),
        -AMPLITUDE * w * w * np.sin(w * t),
    )


def constant(dt: float) -> Arrays:
    """Constant speed 0.8 rad/s over the range, reversing at its ends (a triangle wave)."""
    speed, span = 0.8, 2 * AMPLITUDE
    t = np.arange(1, STEPS + 1) * dt
    position = (speed * t) % (2 * span)
    rising = position < span
    phi = CENTER - AMPLITUDE + np.where(rising, position, 2 * span - position)
    return phi, np.where(rising, speed, -speed), np.zeros(STEPS)


def models() -> dict[str, RenderModel]:
    out = {f"preset {name}": load_preset(name) for name in preset_names()}
    out.update({f"component {name}": from_toml(text) for name, text in COMPONENTS.items()})
    return out


MODELS = models()


def python_run(
    model: RenderModel, motion: Arrays, dt: float, start: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.uint8]]:
    phi, v, a = motion
    state = render.initial_state(model, start, 0.0)
    torque = np.empty(len(phi))
    parts = np.empty((len(phi), len(model.components)))
    phase = np.empty(len(phi), dtype=np.uint8)
    step, view = render.step, render.theta_phase
    for i in range(len(phi)):
        state, torque[i] = step(model, state, float(phi[i]), float(v[i]), float(a[i]), dt)
        parts[i] = state.torques
        phase[i] = view(model, state)[1]
    return torque, parts, phase


@pytest.mark.parametrize("dt", [1e-3, 1e-4], ids=["1kHz", "10kHz"])
@pytest.mark.parametrize("drive", [sine, constant], ids=["sine", "constant"])
@pytest.mark.parametrize("name", list(MODELS))
def test_the_float32_render_model_follows_the_python_one(
    firmware_build: Path, name: str, drive: Callable[[float], Arrays], dt: float
) -> None:
    model = MODELS[name]
    # Both are fed the float32 samples the C core receives.
    motion: Arrays = tuple(  # type: ignore[assignment]
        np.asarray(x, dtype=np.float32).astype(np.float64) for x in drive(dt)
    )
    phi = motion[0]
    start = float(np.float32(CENTER))
    py_torque, py_parts, py_phase = python_run(model, motion, dt, start)
    c_run = CRenderModel(model, dt, phi=start).run(*motion, dt)

    py_transitions = np.flatnonzero(np.diff(py_phase.astype(int)) != 0) + 1
    c_transitions = np.flatnonzero(np.diff(c_run.phase.astype(int)) != 0) + 1
    if any(c.kind in ("crepitus", "roughness") for c in model.components):
        assert len(py_transitions) >= 6, "the drive must exercise stick and slip"
    transitions = np.concatenate([py_transitions, c_transitions])
    near = np.zeros(len(phi), dtype=bool)
    for offset in (-1, 0, 1):
        near[np.clip(transitions + offset, 0, len(phi) - 1)] = True
    disagree = np.flatnonzero(py_phase != c_run.phase)
    assert not np.any(~near[disagree]), f"phases differ away from a transition at {disagree[:5]}"
    # The torque over every step, those of a transition one step apart included.
    peak = model.peak_torque()
    error = py_torque - c_run.torque.astype(np.float64)
    rms = float(np.sqrt(np.mean(error**2)))
    assert rms <= 0.01 * peak, (rms, peak)
    assert float(np.max(np.abs(py_torque))) > 0.05 * peak, "the drive must load the model"
    for k, component in enumerate(model.components):
        part_peak = component.spec.peak_torque(component.params)
        part_error = py_parts[:, k] - c_run.parts[:, k].astype(np.float64)
        part_rms = float(np.sqrt(np.mean(part_error**2)))
        assert part_rms <= 0.01 * part_peak, (component.name, part_rms, part_peak)


@pytest.mark.parametrize("seed", [0, 7, 2**40 + 3])
def test_the_roughness_profile_is_the_same_function_of_angle_as_pythons(seed: int) -> None:
    """The uploaded coefficients give back the Python table, and the firmware evaluates the
    same T_smax factor as Python's table at every angle."""
    params = RoughnessParams(grains_per_radian=12.0, depth=0.6, seed=seed)
    frequencies, amplitudes, phases, inverse_peak = roughness_coefficients(params)
    angles = params.origin + np.arange(len(params.table)) / params.inverse_spacing
    ours = np.sin(2 * np.pi * np.outer(angles, frequencies) + phases) @ amplitudes * inverse_peak
    table = np.array([t.max_static_torque for t in params.table]) / 0.8 - 1.0
    assert np.allclose(params.depth * ours, table, atol=1e-9)
    assert np.ptp(table) > 0.5, "the profile varies with angle"
    other = RoughnessParams(grains_per_radian=12.0, depth=0.6, seed=seed + 1)
    assert not np.allclose(roughness_coefficients(other)[0], frequencies)
    # The firmware's T_smax factor, at angles all over the profile (and beyond its ends).
    model = RenderModel((Component("roughness", "roughness", params),))
    c_model = CRenderModel(model, 1e-3)
    angles = np.linspace(-1.0, 3.0, 4001).astype(np.float32).astype(np.float64)
    python = np.array([params.at(float(a)).max_static_torque / 0.8 for a in angles])
    firmware = np.array([c_model.roughness_factor(0, float(a)) for a in angles])
    assert np.max(np.abs(python - firmware)) < 1e-5


def test_a_model_the_device_cannot_render_is_refused_naming_component_and_field() -> None:
    stiff = from_toml(
        """
        [[component]]
        kind = "crepitus"
        [[component]]
        kind = "rigidity"
        name = "tone"
        torque = 0.5
        presliding_stiffness = 900.0
        """
    )
    # b = 0.3 N·m·s/rad: at 1 kHz K < 600 N·m/rad in total; at 10 kHz K < 6000.
    with pytest.raises(FirmwareModelRefused, match=r"'tone' \(rigidity\): presliding_stiffness"):
        CRenderModel(stiff, 1e-3)
    CRenderModel(stiff, 1e-4)
    with pytest.raises(FirmwareModelRefused, match=r"'contracture' .*limit_angle"):
        CRenderModel(from_toml('[[component]]\nkind = "contracture"\nlimit_angle = 2.35\n'), 1e-3)
    too_much = from_toml(
        '[[component]]\nkind = "rigidity"\ntorque = 1.5\n'
        '[[component]]\nkind = "spasticity"\nmax_torque = 2.0\nreflex_stiffness = 10.0\n'
    )
    with pytest.raises(FirmwareModelRefused, match="is more than the device can present"):
        CRenderModel(too_much, 1e-3, RE35_LIMITS)
