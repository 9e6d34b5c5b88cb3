"""Shared fixtures: the shipped adaptive designs and the RE35 dummy's limits."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.study.adaptive.schema import DeviceLimits, OptimizeSpec, ThresholdSpec, load_adaptive

ROOT = Path(__file__).resolve().parents[3]
DESIGNS = ROOT / "experiments"
SURFACES = ROOT / "experiments" / "surfaces"
#: RE35 dummy: 1.5 A × 1.87 N·m/A; 1 ms period; the relaxed leg's 0.3 N·m·s/rad.
LIMITS = DeviceLimits(torque_limit=2.8, period=0.001, damping=0.3)


@pytest.fixture
def best_spec() -> OptimizeSpec:
    spec = load_adaptive(DESIGNS / "adaptive_best.toml", LIMITS)
    assert isinstance(spec, OptimizeSpec)
    return spec


@pytest.fixture
def threshold_spec() -> ThresholdSpec:
    spec = load_adaptive(DESIGNS / "threshold_t_smax.toml", LIMITS)
    assert isinstance(spec, ThresholdSpec)
    return spec
