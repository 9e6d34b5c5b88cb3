"""Test devices for the controller: the real simulated knee on a virtual clock, with a hook to
tamper with what the controller reads and a log of what it writes."""

from __future__ import annotations

import time
from collections.abc import Callable

from backend.clock import VirtualClock
from backend.hardware.device import Command, LinkCounters, Sample
from backend.hardware.emulator_device import EmulatedSerialDevice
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


class StallingEmulatedDevice(EmulatedSerialDevice):
    """The emulator device, with a host stall to inject and a log of every sample received.

    ``stall_once(seconds)`` makes the next ``read_sample`` (called by the control loop) block
    for ``seconds`` of real time, as if the host's loop thread were descheduled. When it wakes,
    its first two reads still give the sample from before the stall, as after a whole-host stall
    when the loop runs again before the serial reader has caught up with the queued bytes; the
    stale-sample check sees that sample's true age. The firmware emulator and the serial reader
    run on meanwhile (their threads release the GIL while the loop sleeps), as the MCU would.

    ``received`` logs every sample the serial reader published (``(host_time, sample)``), not
    only the ones the loop read; ``stall_started``/``stall_ended`` are the stall's
    ``time.monotonic()`` bounds (the clock of ``Sample.host_time``).
    """

    def __init__(self, profile: DeviceProfile) -> None:
        super().__init__(profile)
        self.received: list[Sample] = []
        self.stall_started = 0.0
        self.stall_ended = 0.0
        self._stall_s = 0.0
        self._held: Sample | None = None
        self._held_reads = 0

    # The reader thread publishes each sample by assigning ``_latest``: log it on the way.
    @property  # type: ignore[override]
    def _latest(self) -> Sample | None:
        return self.__dict__.get("_published")

    @_latest.setter
    def _latest(self, sample: Sample | None) -> None:
        self.__dict__["_published"] = sample
        if sample is not None:
            self.received.append(sample)

    def stall_once(self, seconds: float) -> None:
        self._stall_s = seconds

    def read_sample(self) -> Sample | None:
        if self._stall_s > 0.0:
            seconds, self._stall_s = self._stall_s, 0.0
            self.stall_started = time.monotonic()
            held = super().read_sample()
            # The latest sample as the stall begins: taken as just received, so that its age
            # when the loop wakes is the stall's, not also the serial reader's lag of the moment.
            self._held = held._replace(host_time=self.stall_started) if held is not None else None
            time.sleep(seconds)
            self.stall_ended = time.monotonic()
            self._held_reads = 1  # this read and the next give the pre-stall sample
            return self._held
        if self._held_reads > 0:
            self._held_reads -= 1
            return self._held
        return super().read_sample()

    def samples_between(self, start: float, end: float) -> list[Sample]:
        """The samples received with ``start <= host_time <= end`` (``time.monotonic()``)."""
        return [s for s in list(self.received) if start <= s.host_time <= end]

    def longest_silence(self) -> list[Sample]:
        """The longest run of consecutive samples that acknowledge the same command: what the
        device sent, by its own account, while no command reached it (a host stall)."""
        samples = list(self.received)
        best: list[Sample] = []
        run: list[Sample] = []
        for sample in samples:
            if run and sample.last_command_seq != run[-1].last_command_seq:
                run = []
            run.append(sample)
            if len(run) > len(best):
                best = list(run)
        return best
