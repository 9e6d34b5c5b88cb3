"""Adaptive designs (issue 14): best-parameter search from ratings and discrimination thresholds.

- :mod:`.schema`: the TOML of an adaptive design (``kind = "optimize" | "threshold"``) and its
  checks against the device's torque limit and the passivity bound.
- :mod:`.space`: the continuous parameter box and its normalized coordinates.
- :mod:`.optimize`: the Gaussian-process chooser (pure ``next_trial(state)`` /
  ``update(state, answer)`` on JSON-serialisable state).
- :mod:`.threshold`: the QUEST+ chooser of two-interval trials.
- :mod:`.surface` and :mod:`.simulate`: the offline check, ``crepitus adaptive simulate``.

Adaptive files sit beside the grid files in ``experiments/*.toml``, told apart by their
``kind``; the grid loader of :mod:`backend.study.design` skips them and
:func:`.lab.load_all_designs` reads both (and any file in ``experiments/adaptive/``).
"""
