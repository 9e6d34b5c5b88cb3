"""The full-rate trial trace's columns: one schema for the controller, the store and exports.

t [s] (device time), φ ``phi`` [rad], φ̇ ``phi_dot`` [rad/s], θ ``theta`` [rad], presented torque
T ``torque`` [N·m], ``torque_commanded`` [N·m] (the presented torque the command delivers after
the actuator's saturation, same sign as ``torque``; equal to it unless saturated, 0 while the
output is off), motor current ``command`` [A], ``phase`` (1 = stick, 0 = slip; the words
``stick``/``slip`` in CSV) and ``flags`` (controller status bits). See docs/interfaces.md.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

import numpy as np

#: Column name → stored dtype, in column order.
TRACE_DTYPES: Final = MappingProxyType(
    {
        "t": np.float64,
        "phi": np.float64,
        "phi_dot": np.float64,
        "theta": np.float64,
        "torque": np.float64,
        "torque_commanded": np.float64,
        "command": np.float64,
        "phase": np.int8,
        "flags": np.uint32,
    }
)

#: A trial's link quality, in this order (controller recording, ``trial_quality`` table, export):
#: ``ticks`` (loop ticks), ``new_sample_fraction`` (0–1), ``longest_gap_ms`` [ms],
#: ``bad_frames``, ``crc_errors``, ``saturated_ticks``, ``degraded`` (1/0).
QUALITY_KEYS: Final = (
    "ticks",
    "new_sample_fraction",
    "longest_gap_ms",
    "bad_frames",
    "crc_errors",
    "saturated_ticks",
    "degraded",
)
