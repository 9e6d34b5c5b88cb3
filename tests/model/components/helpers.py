"""Prescribed motions and a runner for render models in the component tests."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from backend.model import render
from backend.model.render import Component, RenderModel

Motion = Callable[[float], tuple[float, float, float]]


def one(name: str, kind: str, params: object) -> RenderModel:
    return RenderModel((Component(name, kind, params),))


def sine(amplitude: float, frequency: float, center: float = 0.0) -> Motion:
    w = 2 * math.pi * frequency

    def motion(t: float) -> tuple[float, float, float]:
        s, c = math.sin(w * t), math.cos(w * t)
        return center + amplitude * s, amplitude * w * c, -amplitude * w * w * s

    return motion


def constant(velocity: float, start: float = 0.0) -> Motion:
    return lambda t: (start + velocity * t, velocity, 0.0)


@dataclass
class Run:
    t: npt.NDArray[np.float64]
    phi: npt.NDArray[np.float64]
    phi_dot: npt.NDArray[np.float64]
    torque: npt.NDArray[np.float64]
    parts: npt.NDArray[np.float64]  # samples × components
    phase: npt.NDArray[np.float64]

    def work(self) -> npt.NDArray[np.float64]:
        """Cumulative ∫T dφ [J] (trapezoid), taken from the wearer when positive."""
        increments = 0.5 * (self.torque[1:] + self.torque[:-1]) * np.diff(self.phi)
        return np.concatenate(([0.0], np.cumsum(increments)))


def run(model: RenderModel, motion: Motion, dt: float, duration: float) -> Run:
    n = round(duration / dt)
    phi, v, _ = motion(0.0)
    state = render.initial_state(model, phi, v)
    out = np.zeros((n + 1, 5))
    parts = np.zeros((n + 1, len(model.components)))
    out[0] = (0.0, phi, v, 0.0, 1)
    step = render.step
    for i in range(1, n + 1):
        phi, v, a = motion(i * dt)
        state, torque = step(model, state, phi, v, a, dt)
        out[i] = (i * dt, phi, v, torque, render.theta_phase(model, state)[1])
        parts[i] = state.torques
    return Run(out[:, 0], out[:, 1], out[:, 2], out[:, 3], parts, out[:, 4])


def spectrum_peak(
    signal: npt.NDArray[np.float64], dt: float, low: float = 0.5
) -> float:
    """The frequency [Hz] of the largest spectral peak above ``low`` Hz (Hann, zero-padded)."""
    x = signal - signal.mean()
    x = x * np.hanning(len(x))
    n = 1 << (len(x) * 8 - 1).bit_length()
    power = np.abs(np.fft.rfft(x, n))
    freqs = np.fft.rfftfreq(n, dt)
    power[freqs < low] = 0.0
    return float(freqs[int(np.argmax(power))])
