"""The real-time controller: 1 kHz loop, safety supervisor, telemetry and timing statistics."""

from backend.control.controller import Controller, ControllerError, ControllerStatus
from backend.control.process import ProcessController
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
from backend.control.telemetry import LiveSample, LiveSubscription, TrialRecording

#: Either controller: the loop in a thread of this process, or in its own process.
AnyController = Controller | ProcessController

__all__ = [
    "AnyController",
    "ControlFlag",
    "ControlSettings",
    "Controller",
    "ControllerError",
    "ControllerStatus",
    "LiveSample",
    "LiveSubscription",
    "ProcessController",
    "SafetySupervisor",
    "TrialRecording",
]
