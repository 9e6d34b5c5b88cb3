"""The controller's refusal, shared by the controller and what it is assembled from."""

from __future__ import annotations


class ControllerError(RuntimeError):
    """A request the controller refuses (not running, e-stopped, faulted, no trial, ...)."""
