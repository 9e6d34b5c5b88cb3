"""The loop tests the supervisor's limits itself before it calls the supervisor (a call a tick
saved for each check); at and around every limit, and for NaN and ±inf, the loop latches a
fault exactly when the supervisor's own check gives one, and the same reason."""

from __future__ import annotations

import math

import pytest

from backend.clock import VirtualClock
from backend.control.loop import ControlLoop
from backend.control.requests import LoopRequests, Trial
from backend.control.settings import ControlSettings
from backend.control.supervisor import SafetySupervisor
from backend.control.update import Measured, Output
from backend.hardware.device import Sample
from backend.hardware.sim_device import SimulatedDevice

SUPERVISOR = SafetySupervisor(
    current_limit=1.5, joint_min=-0.3, joint_max=2.0, velocity_limit=5.0, stale_s=0.015,
    render_stale_s=0.25,
)  # fmt: skip
INF, NAN = math.inf, math.nan


def around(limit: float) -> list[float]:
    """The limit, the floats next to it, and a little either side."""
    return [
        limit,
        math.nextafter(limit, INF),
        math.nextafter(limit, -INF),
        limit * (1 + 1e-9),
        limit * (1 + 2e-9),
        -limit,
        math.nextafter(-limit, INF),
        math.nextafter(-limit, -INF),
    ]


EDGES = [0.0, -0.0, NAN, INF, -INF, 1e308, -1e308]


class Scripted:
    """A device whose next sample the test sets; commands are dropped."""

    streams_samples = False
    sample: Sample | None = None

    def read_sample(self) -> Sample | None:
        return self.sample

    def write_command(self, command: object) -> None:
        pass


def loop() -> tuple[ControlLoop, LoopRequests, Scripted]:
    requests = LoopRequests()
    device = Scripted()
    clock = VirtualClock()
    control = ControlLoop(device, ControlSettings(), SUPERVISOR, requests, clock)  # type: ignore[arg-type]
    return control, requests, device


def measured(phi: float, phi_dot: float, phi_ddot: float) -> Measured:
    return Measured(1.0, 1.0, phi, phi_dot, phi_ddot, True, None)


MOTIONS = (
    [(phi, 0.0, 0.0) for phi in around(-0.3) + around(2.0) + EDGES]
    + [(1.0, v, 0.0) for v in around(5.0) + EDGES]
    + [(1.0, 0.0, a) for a in EDGES]
)


@pytest.mark.parametrize(("phi", "phi_dot", "phi_ddot"), MOTIONS)
def test_the_loop_faults_on_motion_exactly_when_the_supervisor_does(
    phi: float, phi_dot: float, phi_ddot: float
) -> None:
    control, requests, _ = loop()
    control.update(measured(phi, phi_dot, phi_ddot), 0.001, 0)
    expected = SUPERVISOR.check_motion(phi, phi_dot, phi_ddot)
    assert requests.faults == (() if expected is None else (expected,))


class Fixed:
    """An update that asks for one current and presents one torque."""

    renderer = "host"

    def __init__(self, current: float, torque: float) -> None:
        self.output = Output(current=current, torque=torque, torque_commanded=torque)

    def update(self, measured: Measured, period: float) -> Output:
        return self.output


COMMANDS = [(current, 0.1) for current in around(1.5) + EDGES] + [(0.5, torque) for torque in EDGES]


@pytest.mark.parametrize(("current", "torque"), COMMANDS)
def test_the_loop_refuses_a_command_exactly_when_the_supervisor_does(
    current: float, torque: float
) -> None:
    control, requests, _ = loop()
    requests.put(Trial("k", Fixed(current, torque), None))
    output, enable, _ = control.update(measured(1.0, 0.0, 0.0), 0.001, 0)
    expected = SUPERVISOR.check_command(torque, current)
    assert requests.faults == (() if expected is None else (expected,))
    assert enable is (expected is None)
    if expected is not None:
        assert output.current == 0.0 and requests.cut_trial is not None


@pytest.mark.parametrize("rendering", [False, True])
@pytest.mark.parametrize(
    "age", [0.0, 0.015, 0.015 + 0.5e-9, 0.015 + 2e-9, 0.25, 0.25 + 2e-9, 1.0, INF, NAN]
)
def test_the_loop_finds_a_sample_stale_exactly_when_the_supervisor_does(
    age: float, rendering: bool
) -> None:
    control, requests, device = loop()

    class Rendering(Fixed):
        renderer = "device" if rendering else "host"

    requests.put(Trial("k", Rendering(0.0, 0.0), None))
    now = 100.0
    device.sample = Sample(1, 1000, 0, 0.5, 0.0, 0, 0, 0, now - age)
    _, flags = control.read(now, 0)
    expected = SUPERVISOR.check_sample(device.sample, now, rendering)
    assert requests.faults == (() if expected is None else (expected,))
    assert bool(flags & 32) is (expected is not None)  # ControlFlag.STALE


def test_a_missing_sample_is_stale() -> None:
    control, requests, _ = loop()
    requests.put(Trial("k", Fixed(0.0, 0.0), None))
    control.read(1.0, 0)
    assert requests.faults == ("no_samples",)


def test_a_limit_that_is_not_finite_leaves_every_test_to_the_supervisor() -> None:
    supervisor = SafetySupervisor(
        current_limit=INF, joint_min=-INF, joint_max=INF, velocity_limit=INF, stale_s=0.015
    )
    requests = LoopRequests()
    control = ControlLoop(
        SimulatedDevice(), ControlSettings(), supervisor, requests, VirtualClock()
    )
    control.update(measured(INF, 0.0, 0.0), 0.001, 0)
    assert requests.faults == (supervisor.check_motion(INF, 0.0, 0.0),)
    assert requests.faults[0].startswith("nan")
