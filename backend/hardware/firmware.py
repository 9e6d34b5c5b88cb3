"""The firmware's behaviour, independent of transport: what the MCU of the dummy does.

:class:`FirmwareCore` holds the plant (the simulated knee), the watchdog, the e-stop latch and
the fault latch. The simulated device drives it in-process; the firmware emulator drives it
from a pseudo-terminal. Time is passed in (device µs), never read from a clock here.

Safety rules implemented here (the device protects itself whatever the host does):

* the output is off at power-up and after every handshake;
* the output follows the setpoint only while the last command asked for ``enable`` and no fault
  or e-stop is latched; the setpoint is clamped to the current limit;
* a watchdog, armed by every valid command, latches ``WATCHDOG`` and zeroes the current if no
  valid command arrives within ``watchdog_ms`` while the output is enabled (with the output
  off there is no torque to stop, so a quiet host between trials is not a fault);
* an e-stop latches; faults and the e-stop stay latched until a command with ``CLEAR_FAULTS``
  (and without ``ESTOP``) — the explicit re-enable — after which a further command must ask for
  ``enable``.
"""

from __future__ import annotations

import math
from typing import Final, Protocol

from backend.hardware.device import DeviceFault, StatusFlag
from backend.hardware.protocol import (
    PROTOCOL_VERSION,
    CommandFlag,
    CommandMessage,
    FaultReport,
    Hello,
    HelloRequest,
    SampleMessage,
)

FIRMWARE_VERSION: Final = (1, 0, 0)
DEFAULT_WATCHDOG_MS: Final = 20
#: Measured current above this multiple of the limit latches OVERCURRENT.
OVERCURRENT_FACTOR: Final = 1.25


class Plant(Protocol):
    """What the firmware needs of the physics (``backend.model.knee.KneePlant`` fits)."""

    def step(self, current_command_a: float, dt: float) -> None: ...

    @property
    def encoder_count(self) -> int: ...

    @property
    def motor_current(self) -> float: ...


class FirmwareCore:
    """One device's firmware state machine. Not thread-safe: one owner calls it.

    Args:
        plant: the physics stepped with the applied current [A].
        device_id: reported at the handshake.
        counts_per_rev: encoder counts per motor revolution (reported).
        gear_ratio: reported.
        current_limit: clamp for the setpoint [A] (reported).
        watchdog_ms: default watchdog time [ms]; a handshake may set another.
        substep_us: physics step [µs]; finer than the control period so the host sees a plant.
    """

    def __init__(
        self,
        plant: Plant,
        *,
        device_id: str,
        counts_per_rev: int,
        gear_ratio: float,
        current_limit: float,
        watchdog_ms: int = DEFAULT_WATCHDOG_MS,
        substep_us: int = 250,
    ) -> None:
        if substep_us <= 0:
            raise ValueError(f"substep_us must be > 0 µs, got {substep_us}")
        self.plant = plant
        self.device_id = device_id
        self.counts_per_rev = counts_per_rev
        self.gear_ratio = gear_ratio
        self.current_limit = current_limit
        self.default_watchdog_ms = watchdog_ms
        self.watchdog_ms = watchdog_ms
        self.substep_us = substep_us
        self.faults = 0
        self.setpoint = 0.0
        self.enabled = False
        self.current_limited = False
        self.watchdog_armed = False
        self.last_command_us = 0
        self.last_command_seq = 0
        self.applied_current = 0.0
        self.time_us = 0
        self.sample_seq = 0
        self.commands_received = 0
        self._pending_reports: list[FaultReport] = []

    # -- messages -----------------------------------------------------------------------------

    def handle_hello_request(self, request: HelloRequest, now_us: int) -> Hello:
        """Start a session: output off, watchdog disarmed, watchdog time set if requested."""
        self.watchdog_ms = (
            request.watchdog_ms if request.watchdog_ms > 0 else (self.default_watchdog_ms)
        )
        self.enabled = False
        self.setpoint = 0.0
        self.watchdog_armed = False
        return Hello(
            device_id=self.device_id,
            firmware_version=FIRMWARE_VERSION,
            counts_per_rev=self.counts_per_rev,
            gear_ratio=self.gear_ratio,
            current_limit=self.current_limit,
            protocol_version=PROTOCOL_VERSION,
            watchdog_ms=self.watchdog_ms,
        )

    def handle_command(self, command: CommandMessage, now_us: int) -> None:
        """Apply one command (the heartbeat)."""
        self.commands_received += 1
        self.last_command_us = now_us
        self.last_command_seq = command.seq
        self.watchdog_armed = True
        flags = CommandFlag(command.flags & 0x07)
        if CommandFlag.ESTOP in flags:
            self._latch(DeviceFault.ESTOP, now_us, "e-stop requested by the host")
        elif CommandFlag.CLEAR_FAULTS in flags:
            self.faults = 0
            self.enabled = False
            self.setpoint = 0.0
            return
        if not math.isfinite(command.current_setpoint):
            self._latch(DeviceFault.COMMAND_INVALID, now_us, "non-finite current setpoint")
        self.enabled = CommandFlag.ENABLE in flags and self.faults == 0
        setpoint = command.current_setpoint if self.enabled else 0.0
        limit = self.current_limit
        self.current_limited = abs(setpoint) > limit
        self.setpoint = max(-limit, min(limit, setpoint))

    def take_fault_reports(self) -> list[FaultReport]:
        """Fault reports latched since the last call (to send to the host)."""
        reports, self._pending_reports = self._pending_reports, []
        return reports

    # -- time ---------------------------------------------------------------------------------

    def advance(self, now_us: int) -> None:
        """Run the physics and the watchdog from the last time up to ``now_us``."""
        while self.time_us + self.substep_us <= now_us:
            self.time_us += self.substep_us
            self._check_watchdog()
            self.applied_current = self.setpoint if self.enabled and self.faults == 0 else 0.0
            self.plant.step(self.applied_current, self.substep_us * 1e-6)
            if abs(self.plant.motor_current) > OVERCURRENT_FACTOR * self.current_limit:
                self._latch(DeviceFault.OVERCURRENT, self.time_us, "measured current over limit")
        self._check_watchdog()

    def jump_to(self, now_us: int) -> None:
        """Move the clock to ``now_us`` without running the physics (a catch-up cap)."""
        self.time_us = max(self.time_us, now_us - self.substep_us)

    def _check_watchdog(self) -> None:
        if self.watchdog_armed and self.time_us - self.last_command_us > self.watchdog_ms * 1000:
            self.watchdog_armed = False
            if self.enabled:
                self._latch(
                    DeviceFault.WATCHDOG, self.time_us, f"no command for {self.watchdog_ms} ms"
                )
            else:
                # Output already off: nothing to protect, so nothing to latch. The next
                # command re-arms the watchdog; an enable still needs a fresh command.
                self.setpoint = 0.0

    def _latch(self, fault: DeviceFault, now_us: int, reason: str) -> None:
        new = not self.faults & fault
        self.faults |= fault
        self.enabled = False
        self.setpoint = 0.0
        self.applied_current = 0.0
        if new:
            self._pending_reports.append(FaultReport(now_us, self.faults, reason))

    def sample(self) -> SampleMessage:
        """The measurement at the current device time; increments the sample sequence."""
        self.sample_seq = (self.sample_seq + 1) & 0xFFFFFFFF
        status = StatusFlag.NONE
        if self.enabled and self.faults == 0:
            status |= StatusFlag.ENABLED
        if self.faults & DeviceFault.ESTOP:
            status |= StatusFlag.ESTOPPED
        if self.faults:
            status |= StatusFlag.FAULTED
        if self.current_limited:
            status |= StatusFlag.CURRENT_LIMITED
        if self.watchdog_armed:
            status |= StatusFlag.WATCHDOG_ARMED
        return SampleMessage(
            seq=self.sample_seq,
            time_us=self.time_us,
            encoder_count=int(self.plant.encoder_count),
            current=float(self.plant.motor_current),
            status=int(status),
            faults=self.faults,
            last_command_seq=self.last_command_seq,
        )
