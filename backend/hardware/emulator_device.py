"""The ``emulator`` device spec: the C firmware behind a pty (:mod:`firmware_pty`), in-process,
with a :class:`~backend.hardware.serial_device.SerialDevice` talking to it — the real serial path
(pyserial, COBS, CRC, watchdog) without hardware.
"""

from __future__ import annotations

from backend.hardware.device import DeviceInfo
from backend.hardware.firmware_pty import EMULATOR_TICK_US, FaultInjection, FirmwareEmulator
from backend.hardware.profile import DeviceProfile
from backend.hardware.profiled_knee import KneeTruth, build_firmware
from backend.hardware.serial_device import SerialDevice
from backend.model.drive import Trajectory, VirtualHand


class EmulatedSerialDevice(SerialDevice):
    """A :class:`SerialDevice` that starts its own :class:`FirmwareEmulator` on ``open`` and
    stops it on ``close``. ``self.emulator`` gives tests the fault-injection handles."""

    def __init__(
        self,
        profile: DeviceProfile,
        *,
        drive: VirtualHand | Trajectory | None = None,
        truth: KneeTruth | None = None,
        injection: FaultInjection | None = None,
        watchdog_ms: int = 0,
    ) -> None:
        super().__init__("", profile, kind="emulator", watchdog_ms=watchdog_ms)
        self._drive = drive
        self._truth = truth
        self._injection = injection
        self.emulator: FirmwareEmulator | None = None

    def open(self) -> DeviceInfo:
        self.emulator = FirmwareEmulator(
            build_firmware(self.profile, self._drive, self._truth, EMULATOR_TICK_US),
            injection=self._injection,
        )
        self.url = self.emulator.start()
        try:
            return super().open()
        except BaseException:
            self.emulator.stop()
            raise

    def close(self) -> None:
        super().close()
        if self.emulator is not None:
            self.emulator.stop()
