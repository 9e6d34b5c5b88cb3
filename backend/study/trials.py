"""The trial list: a pure function of (design, seed).

Method ``random`` as in PsychoPy's ``TrialHandler``: each set is a fresh random permutation of
all combinations. With ``forbid_boundary_repeat`` the first trial of a set is swapped with a
random later position whenever it would repeat the combination that ended the previous set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.model.params import StickSlipParams
from backend.model.render import RenderModel
from backend.study.design import ExperimentDesign


@dataclass(frozen=True, slots=True)
class PlannedTrial:
    """One planned trial.

    Attributes:
        set_number: 1-based set (repetition).
        index_in_set: 1-based position within the set.
        overall_index: 1-based position in the whole session (1..54 for the paper).
        combination: index into :attr:`ExperimentDesign.combinations`.
        model: the render model the trial renders (for a crepitus-only design the paper model
            as one component, :func:`backend.model.render.from_stick_slip`).
        params: the paper model's parameters (J, k_r, T_k, T_smax) when the trial renders the
            crepitus-only model, which the paper's ANOVA analyses; None for a composed model.
    """

    set_number: int
    index_in_set: int
    overall_index: int
    combination: int
    model: RenderModel
    params: StickSlipParams | None


def set_orders(
    combination_count: int, sets: int, seed: int, forbid_boundary_repeat: bool
) -> tuple[tuple[int, ...], ...]:
    """The combination order of each set, from a NumPy PCG64 generator seeded with ``seed``."""
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    rng = np.random.default_rng(seed)
    orders: list[tuple[int, ...]] = []
    for _ in range(sets):
        order = [int(i) for i in rng.permutation(combination_count)]
        if (
            forbid_boundary_repeat
            and orders
            and combination_count > 1
            and (order[0] == orders[-1][-1])
        ):
            swap = int(rng.integers(1, combination_count))
            order[0], order[swap] = order[swap], order[0]
        orders.append(tuple(order))
    return tuple(orders)


def build_trial_list(design: ExperimentDesign, seed: int) -> tuple[PlannedTrial, ...]:
    """The immutable trial list of one session: sets in order, each a permutation."""
    orders = set_orders(
        len(design.models),
        design.sets,
        seed,
        design.spec.protocol.forbid_boundary_repeat,
    )
    trials: list[PlannedTrial] = []
    for set_index, order in enumerate(orders):
        for position, combination in enumerate(order):
            trials.append(
                PlannedTrial(
                    set_number=set_index + 1,
                    index_in_set=position + 1,
                    overall_index=len(trials) + 1,
                    combination=combination,
                    model=design.models[combination],
                    params=design.combinations[combination],
                )
            )
    return tuple(trials)
