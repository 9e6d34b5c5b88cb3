"""The simulated board keeps the firmware's FAULT reports while it streams samples: they are
searched for in batches, so none is lost or reordered among seconds of samples."""

from backend.hardware.device import DeviceFault
from backend.hardware.firmware_board import FirmwareBoard
from backend.hardware.profile import load_profile
from backend.hardware.profiled_knee import build_firmware
from backend.hardware.protocol import CommandFlag, CommandMessage, HelloRequest


def streaming_board() -> FirmwareBoard:
    board = build_firmware(load_profile())
    board.handle_hello_request(HelloRequest(2, 20), 0)
    return board


def test_fault_reports_among_seconds_of_samples_are_all_kept_in_order() -> None:
    board = streaming_board()
    board.handle_command(CommandMessage(1, 0.2, int(CommandFlag.ENABLE), 0), 1_000)
    board.advance(3_000_000)  # the watchdog latches at 21 ms, then 3 s of samples stream
    sent = len(board.transmit())
    assert sent > 2 * 65_536  # more than two scan batches of bytes went by
    board.estop_input = True
    board.advance(3_010_000)
    reports = board.take_fault_reports()
    assert [r.faults & (DeviceFault.WATCHDOG | DeviceFault.ESTOP) for r in reports][:1] == [
        DeviceFault.WATCHDOG
    ]
    assert reports[-1].faults & DeviceFault.ESTOP
    assert [r.time_us for r in reports] == sorted(r.time_us for r in reports)
    assert board.take_fault_reports() == []


def test_a_report_is_taken_the_moment_it_was_sent_not_a_batch_later() -> None:
    board = streaming_board()
    board.handle_command(CommandMessage(1, 0.2, int(CommandFlag.ENABLE), 0), 1_000)
    board.advance(30_000)  # far fewer bytes than a batch
    reports = board.take_fault_reports()
    assert len(reports) == 1 and reports[0].faults & DeviceFault.WATCHDOG
