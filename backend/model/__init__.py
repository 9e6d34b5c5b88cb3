"""The pure physics of the patient dummy: no I/O, no clock; time and period are passed in.

* :mod:`backend.model.params`: the crepitus parameters (J, k_r, T_k, T_smax).
* :mod:`backend.model.stick_slip`: the paper's stick-slip model, stepped exactly.
* :mod:`backend.model.actuator`: gear-friction compensation, saturation, torque → current.
* :mod:`backend.model.estimator`: velocity and acceleration from encoder angles.
* :mod:`backend.model.drive` and :mod:`backend.model.knee`: the simulated dummy and wearer.
* :mod:`backend.model.components`: the symptom library's rendering components.
* :mod:`backend.model.render`: render models, ordered components whose torques sum.

The named render models of ``presets/`` are read by :mod:`backend.study.presets` (file I/O does
not belong in the model).
"""

from backend.model.params import PAPER_BEST, PAPER_REFERENCE, SYMBOLS, UNITS, StickSlipParams
from backend.model.stick_slip import Phase, StickSlipState, initial_state, step

__all__ = [
    "PAPER_BEST",
    "PAPER_REFERENCE",
    "SYMBOLS",
    "UNITS",
    "Phase",
    "StickSlipParams",
    "StickSlipState",
    "initial_state",
    "step",
]
