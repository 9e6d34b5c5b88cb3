"""Test devices for the controller: the real simulated knee on a virtual clock, with a hook to
tamper with what the controller reads and a log of what it writes."""

from __future__ import annotations

from collections.abc import Callable

from backend.clock import VirtualClock
from backend.hardware.device import Command, LinkCounters, Sample
from backend.hardware.profile import DeviceProfile, load_profile
from backend.hardware.sim_device import SimulatedDevice

#: A stale-sample limit [ms] for the tests on the real clock whose subject is not staleness
#: (the pty emulator, the controller process): a loaded 2-core machine stalls for 100+ ms.
TOLERANT_STALE_MS = 1000.0


def relaxed_profile(**changes: float | int | str) -> DeviceProfile:
    """The default profile with a watchdog long enough for a loaded test machine (for the
    tests on the real clock: the pty emulator, the controller process)."""
    values: dict[str, float | int | str] = {"watchdog_ms": 1000}
    values.update(changes)
    return load_profile().with_updates(**values)


class TamperedDevice(SimulatedDevice):
    """A :class:`SimulatedDevice` on a virtual clock whose samples pass through ``tamper``
    before the controller sees them (return None to withhold the sample), and whose commands
    are logged together with the sample they followed. ``freeze`` repeats the last sample (its
    ``host_time`` no longer advances); ``link`` is what ``link_counters`` reports."""

    def __init__(self, clock: VirtualClock, profile: DeviceProfile | None = None) -> None:
        super().__init__(profile if profile is not None else load_profile(), clock=clock)
        self.tamper: Callable[[Sample], Sample | None] | None = None
        self.freeze = False
        self._frozen: Sample | None = None
        self.log: list[tuple[Sample | None, Command]] = []
        self._last_read: Sample | None = None
        self.link = LinkCounters()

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
        self.log.append((self._last_read, command))
        super().write_command(command)

    def link_counters(self) -> LinkCounters:
        return self.link

    def commands(self) -> list[tuple[Sample | None, Command]]:
        return list(self.log)
