"""The C firmware core on a simulated board (the logic every device path runs)."""

import pytest

from backend.hardware.device import DeviceFault, StatusFlag
from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.protocol import CommandFlag, CommandMessage, HelloRequest

ENABLE = int(CommandFlag.ENABLE)


class RecordingPlant:
    """A plant that remembers the current it was driven with."""

    def __init__(self) -> None:
        self.currents: list[float] = []
        self.encoder_count = 0
        self.motor_current = 0.0

    def step(self, current_command_a: float, dt: float) -> None:
        self.currents.append(current_command_a)
        self.motor_current = current_command_a


def make_core(watchdog_ms: int = 20) -> tuple[FirmwareBoard, RecordingPlant]:
    plant = RecordingPlant()
    core = FirmwareBoard(
        plant,
        device_id="unit",
        counts_per_rev=2000,
        gear_ratio=86.0,
        current_limit=1.0,
        watchdog_ms=watchdog_ms,
    )
    return core, plant


def test_output_is_off_at_power_up_even_with_a_setpoint_pending() -> None:
    core, plant = make_core()
    core.advance(5_000)
    assert plant.currents and all(current == 0.0 for current in plant.currents)
    assert not core.sample().status & StatusFlag.ENABLED


def test_setpoint_follows_enable_and_is_clamped_to_the_limit() -> None:
    core, plant = make_core()
    core.handle_command(CommandMessage(1, 0.4, ENABLE, 0), 0)
    core.advance(1_000)
    assert plant.currents[-1] == pytest.approx(0.4)
    core.handle_command(CommandMessage(2, 5.0, ENABLE, 0), 1_000)
    core.advance(2_000)
    assert plant.currents[-1] == pytest.approx(1.0)
    assert core.sample().status & StatusFlag.CURRENT_LIMITED
    core.handle_command(CommandMessage(3, 0.4, 0, 0), 2_000)
    core.advance(3_000)
    assert plant.currents[-1] == 0.0


def test_watchdog_latches_and_zeroes_the_current_until_re_enabled() -> None:
    core, plant = make_core(watchdog_ms=20)
    core.handle_command(CommandMessage(1, 0.5, ENABLE, 0), 0)
    core.advance(19_000)
    assert plant.currents[-1] == pytest.approx(0.5)
    core.advance(21_000)
    assert plant.currents[-1] == 0.0
    assert core.faults & DeviceFault.WATCHDOG
    assert core.take_fault_reports()[0].faults & DeviceFault.WATCHDOG
    # A new enable command alone does not restart the output: the fault is latched.
    core.handle_command(CommandMessage(2, 0.5, ENABLE, 0), 21_000)
    core.advance(22_000)
    assert plant.currents[-1] == 0.0
    # Explicit re-enable: clear, then enable.
    core.handle_command(CommandMessage(3, 0.0, int(CommandFlag.CLEAR_FAULTS), 0), 22_000)
    core.handle_command(CommandMessage(4, 0.5, ENABLE, 0), 22_500)
    core.advance(23_000)
    assert core.faults == 0 and plant.currents[-1] == pytest.approx(0.5)


def test_handshake_sets_the_watchdog_and_disables_the_output() -> None:
    core, _ = make_core()
    core.handle_command(CommandMessage(1, 0.5, ENABLE, 0), 0)
    hello = core.handle_hello_request(HelloRequest(1, 50), 100)
    assert hello.watchdog_ms == 50 and not core.enabled and not core.watchdog_armed
    assert core.handle_hello_request(HelloRequest(1, 0), 200).watchdog_ms == 20


def test_estop_latches_through_enable_commands_until_cleared() -> None:
    core, plant = make_core()
    core.handle_command(CommandMessage(1, 0.5, ENABLE, 0), 0)
    core.handle_command(CommandMessage(2, 0.5, ENABLE | int(CommandFlag.ESTOP), 0), 500)
    core.advance(1_000)
    assert plant.currents[-1] == 0.0
    core.handle_command(CommandMessage(3, 0.5, ENABLE, 0), 1_000)
    core.advance(2_000)
    assert plant.currents[-1] == 0.0
    assert core.sample().status & StatusFlag.ESTOPPED
    # Clearing while still asking for e-stop does not clear it.
    core.handle_command(
        CommandMessage(4, 0.0, int(CommandFlag.ESTOP | CommandFlag.CLEAR_FAULTS), 0), 2_000
    )
    assert core.faults & DeviceFault.ESTOP
    core.handle_command(CommandMessage(5, 0.0, int(CommandFlag.CLEAR_FAULTS), 0), 2_500)
    assert core.faults == 0


def test_non_finite_setpoint_latches_a_fault() -> None:
    core, plant = make_core()
    core.handle_command(CommandMessage(1, float("nan"), ENABLE, 0), 0)
    core.advance(1_000)
    assert core.faults & DeviceFault.COMMAND_INVALID
    assert all(current == 0.0 for current in plant.currents)


def test_watchdog_lapse_with_the_output_off_latches_nothing() -> None:
    """Between trials (output disabled) a quiet host is not a fault: nothing to stop."""
    core, plant = make_core(watchdog_ms=20)
    core.handle_command(CommandMessage(1, 0.0, 0, 0), 0)  # heartbeat, output off
    core.advance(200_000)  # 200 ms without a command
    assert core.faults == 0
    assert plant.currents[-1] == 0.0
    assert core.take_fault_reports() == []
    # The next enabling command works at once, and the watchdog guards it again.
    core.handle_command(CommandMessage(2, 0.4, ENABLE, 0), 200_000)
    core.advance(201_000)
    assert plant.currents[-1] == pytest.approx(0.4)
    core.advance(230_000)
    assert core.faults & DeviceFault.WATCHDOG and plant.currents[-1] == 0.0


def test_a_hung_core_is_reset_by_the_independent_watchdog_and_comes_up_at_zero() -> None:
    """The MCU hangs with a current applied: the IWDG (10 ms) resets it, not the host."""
    core, plant = make_core(watchdog_ms=200)
    core.handle_command(CommandMessage(1, 0.5, ENABLE, 0), 0)
    core.advance(5_000)
    assert plant.currents[-1] == pytest.approx(0.5)
    assert not core.advance_hung(12_000)  # 7 ms hung: below the IWDG time, the output holds
    assert plant.currents[-1] == pytest.approx(0.5) and core.resets == 0
    assert core.advance_hung(40_000)  # the rest of a 35 ms stall
    assert core.resets == 1 and plant.currents[-1] == 0.0
    # Zero from the reset on, well before the stall ends (about 10 ms after the last kick).
    assert sum(1 for c in plant.currents if c != 0.0) * core.tick_us < 5_000 + 11_000
    core.advance(45_000)
    assert plant.currents[-1] == 0.0
    assert core.faults & DeviceFault.RESET
    assert any(r.faults & DeviceFault.RESET for r in core.take_fault_reports())
    core.handle_command(CommandMessage(2, 0.5, ENABLE, 0), 45_000)
    core.advance(46_000)
    assert plant.currents[-1] == 0.0  # latched until an explicit clear


def test_version_1_firmware_behaviour_is_kept_for_old_hosts() -> None:
    plant = RecordingPlant()
    core = FirmwareBoard(
        plant,
        device_id="unit",
        counts_per_rev=2000,
        gear_ratio=86.0,
        current_limit=1.0,
        max_protocol=1,
    )
    hello = core.handle_hello_request(HelloRequest(2, 0), 0)
    assert hello.protocol_version == 1
