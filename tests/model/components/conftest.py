"""Every component test runs at the host's 1 kHz and the firmware's 10 kHz control rate."""

from __future__ import annotations

import pytest

PERIODS = (1e-3, 1e-4)


@pytest.fixture(params=PERIODS, ids=["1kHz", "10kHz"])
def dt(request: pytest.FixtureRequest) -> float:
    """The control period [s]."""
    return float(request.param)
