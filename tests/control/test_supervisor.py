import math

import pytest

from backend.control.supervisor import SafetySupervisor
from backend.hardware.device import DeviceFault, Sample

SUPERVISOR = SafetySupervisor(
    current_limit=1.0, joint_min=-0.3, joint_max=2.0, velocity_limit=5.0, stale_s=0.01
)


def sample(host_time: float) -> Sample:
    return Sample(1, 1000, 0, 0.5, 0.0, 0, 0, 0, host_time)


def test_missing_and_stale_samples() -> None:
    assert SUPERVISOR.check_sample(None, 1.0) == "no_samples"
    assert SUPERVISOR.check_sample(sample(1.0), 1.005) is None
    reason = SUPERVISOR.check_sample(sample(1.0), 1.02)
    assert reason is not None and reason.startswith("stale_samples")


def test_device_faults_other_than_estop_are_faults() -> None:
    assert SafetySupervisor.check_device(0) is None
    assert SafetySupervisor.check_device(int(DeviceFault.ESTOP)) is None
    assert SafetySupervisor.check_device(int(DeviceFault.WATCHDOG)) == "device_fault: watchdog"
    both = int(DeviceFault.OVERCURRENT | DeviceFault.ENCODER)
    assert SafetySupervisor.check_device(both) == "device_fault: overcurrent, encoder"


@pytest.mark.parametrize(
    ("phi", "phi_dot", "phi_ddot", "prefix"),
    [
        (math.nan, 0.0, 0.0, "nan"),
        (0.5, math.inf, 0.0, "nan"),
        (0.5, 0.0, math.nan, "nan"),
        (2.01, 0.0, 0.0, "joint_angle_range"),
        (-0.31, 0.0, 0.0, "joint_angle_range"),
        (0.5, 5.1, 0.0, "velocity_limit"),
        (0.5, -5.1, 0.0, "velocity_limit"),
    ],
)
def test_motion_checks(phi: float, phi_dot: float, phi_ddot: float, prefix: str) -> None:
    reason = SUPERVISOR.check_motion(phi, phi_dot, phi_ddot)
    assert reason is not None and reason.startswith(prefix)


def test_motion_inside_the_limits_passes() -> None:
    assert SUPERVISOR.check_motion(2.0, -5.0, 100.0) is None
    assert SUPERVISOR.check_motion(-0.3, 5.0, -100.0) is None


def test_command_checks() -> None:
    assert SUPERVISOR.check_command(0.8, 1.0) is None
    assert SUPERVISOR.check_command(0.8, -1.0) is None
    over = SUPERVISOR.check_command(0.8, 1.01)
    assert over is not None and over.startswith("current_limit")
    nan = SUPERVISOR.check_command(math.nan, 0.0)
    assert nan is not None and nan.startswith("nan")
    assert (SUPERVISOR.check_command(0.0, math.nan) or "").startswith("nan")
