"""Group mode of the ``optimize`` chooser as one session sees it (issue 14, item 2;
docs/adaptive.md, "Group mode"): the history is the pool of every participant's answers; the
budget, the last ``final_trials`` and the stopping rule count the session's own answers.

:mod:`backend.study.adaptive.optimize` counts trials by the history's length (its ``n``): the
Sobol start presents point ``n``, the last ``final_trials`` begin at ``budget − final_trials`` and
:func:`~backend.study.adaptive.optimize.finished` stops at ``budget``. In a pool of ``n`` answers
of which ``own`` are this session's, :func:`session_state` raises the budget by the ``n − own``
others' answers, so the budget and the last trials fall on the session's own trial numbers while
the Sobol start continues the pool's sequence (a new participant joining a pool past the start
goes straight to the surrogate). The stopping rule is checked only once the session has its own
``max(initial_trials, 2)`` answers: a pool that already knows the best does not end a new
participant's session at its first answer. The offset b_p is constant over the box, so a
participant's recommendation has the group's stimulus and its own mean and interval.

Pure and thread-safe, as the chooser (the same pool and ``own`` give the same trial).
"""

from __future__ import annotations

from backend.study.adaptive import optimize


def session_state(state: optimize.OptimizeState, own: int) -> optimize.OptimizeState:
    """``state`` (the pool) with its budget raised by the other sessions' answers.

    Raises:
        ValueError: ``own`` is negative or more than the pool's answers.
    """
    if not 0 <= own <= len(state.history):
        raise ValueError(
            f"own answers {own} must be between 0 and the pool's {len(state.history)}"
        )
    others = len(state.history) - own
    if others == 0:
        return state
    spec = state.spec.model_copy(update={"budget": state.spec.budget + others})
    return optimize.OptimizeState(spec, state.history)


def finished(state: optimize.OptimizeState, own: int) -> bool:
    """Whether the session with ``own`` answers in the pool ``state`` is over: its budget spent,
    or (after its own start) the stopping rule holds on the pool."""
    options = state.spec.optimize
    if own >= state.spec.budget:
        return True
    if own < len(state.history) and own < max(options.initial_trials, 2):
        return False
    return optimize.finished(session_state(state, own))


def next_trial(state: optimize.OptimizeState, own: int, participant: str) -> dict[str, float]:
    """The stimulus to present next to ``participant``, whose session has ``own`` answers in the
    pool ``state``."""
    return optimize.next_trial(session_state(state, own), participant)
