"""Test devices for the controller: the real simulated knee, with a hook to tamper with what
the controller reads and a log of what it writes."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from backend.hardware.device import Command, Sample
from backend.hardware.profile import DeviceProfile, load_profile
from backend.hardware.simulated import SimulatedDevice

#: A stale-sample limit [ms] for tests whose subject is not staleness: a loaded 2-core CI
#: machine stalls for 100+ ms now and then.
TOLERANT_STALE_MS = 1000.0


def relaxed_profile(**changes: float | int | str) -> DeviceProfile:
    """The default profile with a watchdog long enough for a loaded test machine."""
    values: dict[str, float | int | str] = {"watchdog_ms": 1000}
    values.update(changes)
    return load_profile().with_updates(**values)


class TamperedDevice(SimulatedDevice):
    """A :class:`SimulatedDevice` whose samples pass through ``tamper`` before the controller
    sees them (return None to withhold the sample), and whose commands are logged together
    with the sample they followed."""

    def __init__(self, profile: DeviceProfile | None = None) -> None:
        super().__init__(profile if profile is not None else relaxed_profile())
        self.tamper: Callable[[Sample], Sample | None] | None = None
        self.freeze = False
        self._frozen: Sample | None = None
        self.log: list[tuple[Sample | None, Command]] = []
        self._last_read: Sample | None = None
        self._log_lock = threading.Lock()

    def read_sample(self) -> Sample | None:
        if self.freeze and self._frozen is not None:
            sample: Sample | None = self._frozen
        else:
            sample = super().read_sample()
            self._frozen = sample
        if sample is not None and self.tamper is not None:
            sample = self.tamper(sample)
        self._last_read = sample
        return sample

    def write_command(self, command: Command) -> None:
        with self._log_lock:
            self.log.append((self._last_read, command))
        super().write_command(command)

    def commands(self) -> list[tuple[Sample | None, Command]]:
        with self._log_lock:
            return list(self.log)


def wait_for(condition: Callable[[], bool], timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.002)
    return condition()
