"""The real-time controller: 1 kHz loop, safety supervisor, telemetry and timing statistics."""

from backend.control.controller import Controller, ControllerError, ControllerStatus
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
from backend.control.telemetry import LiveSample, LiveSubscription, TrialRecording

__all__ = [
    "ControlFlag",
    "ControlSettings",
    "Controller",
    "ControllerError",
    "ControllerStatus",
    "LiveSample",
    "LiveSubscription",
    "SafetySupervisor",
    "TrialRecording",
]
