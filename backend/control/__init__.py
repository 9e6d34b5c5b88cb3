"""The real-time controller: 1 kHz loop, safety supervisor, telemetry and timing statistics."""

from backend.control.controller import Controller, ControllerError, ControllerStatus
from backend.control.interface import ControllerLike
from backend.control.live import LiveFanout, LiveSample, LiveSubscription
from backend.control.process import ProcessController
from backend.control.settings import ControlSettings
from backend.control.supervisor import ControlFlag, SafetySupervisor
from backend.control.telemetry import TrialRecording
from backend.model.trace import QUALITY_KEYS

__all__ = [
    "QUALITY_KEYS",
    "ControlFlag",
    "ControlSettings",
    "Controller",
    "ControllerError",
    "ControllerLike",
    "ControllerStatus",
    "LiveFanout",
    "LiveSample",
    "LiveSubscription",
    "ProcessController",
    "SafetySupervisor",
    "TrialRecording",
]
