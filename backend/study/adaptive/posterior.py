"""What the console's heat map shows: the surrogate's posterior over two chosen parameters.

:func:`posterior_grid` conditions the surrogate on a state's answers and evaluates its posterior
mean and SD [rating points] on a ``points × points`` grid spanning the box in the two chosen
parameters (uniform in the normalized coordinates, so a log axis is log-spaced), every other
searched parameter held at the incumbent, the posterior-mean argmax
(:func:`backend.study.adaptive.optimize.recommend`). Pure and thread-safe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.study.adaptive import optimize
from backend.study.adaptive.space import ParameterSpace
from backend.study.errors import InvalidInput, InvalidTransition

#: Accepted grid sizes (points per axis).
MIN_POINTS = 2
MAX_POINTS = 64


@dataclass(frozen=True, slots=True)
class PosteriorGrid:
    """The posterior on a grid over parameters ``x`` and ``y``.

    Attributes:
        x / y: the two paper symbols.
        x_values / y_values: the grid's values in their units (``points`` each, ascending).
        mean / sd: posterior mean and SD [rating points], ``mean[j][i]`` at (x_values[i],
            y_values[j]).
        held: the values the other searched parameters are held at (the incumbent's).
        incumbent: the recommendation (posterior-mean argmax over the whole box).
        presented: each answer's (x, y, rating), in answer order.
    """

    x: str
    y: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    mean: tuple[tuple[float, ...], ...]
    sd: tuple[tuple[float, ...], ...]
    held: dict[str, float]
    incumbent: optimize.Recommendation
    presented: tuple[tuple[float, float, float], ...]


def participant_index(state: optimize.OptimizeState, participant: str | None) -> int:
    """The surrogate's index of ``participant`` (codes numbered in order of first answer, as
    :func:`backend.study.adaptive.optimize.fit_surrogate` numbers them); −1 for the group
    surface f (``None``) or a participant without an answer."""
    if participant is None:
        return -1
    codes = list(dict.fromkeys(a.participant for a in state.history))
    return codes.index(participant) if participant in codes else -1


def posterior_grid(
    state: optimize.OptimizeState, x: str, y: str, points: int, participant: str | None = None
) -> PosteriorGrid:
    """The posterior mean and SD over (``x``, ``y``), the others at the incumbent: of the
    group surface f (``participant=None``), or of f plus ``participant``'s offset (group mode;
    with one participant both are the same).

    Raises:
        InvalidInput: ``x`` or ``y`` is not a searched parameter, they are the same, or
            ``points`` is out of range (the message names the field and what is accepted).
        InvalidTransition: no answer yet (the surrogate has nothing to condition on).
    """
    space = ParameterSpace.of(state.spec)
    accepted = ", ".join(space.symbols)
    for field, symbol in (("x", x), ("y", y)):
        if symbol not in space.symbols:
            raise InvalidInput(
                field, f"{symbol!r} is not a searched parameter of this design", accepted
            )
    if x == y:
        raise InvalidInput("y", f"must differ from x ({x})", f"another of {accepted}")
    if not MIN_POINTS <= points <= MAX_POINTS:
        raise InvalidInput(
            "points", f"{points} is out of range", f"{MIN_POINTS} to {MAX_POINTS}"
        )
    if not state.history:
        raise InvalidTransition("no rating yet: the surrogate is shown after the first answer")
    incumbent = optimize.recommend(state, participant)
    model = optimize.fit_surrogate(state)
    ix, iy = space.symbols.index(x), space.symbols.index(y)
    axis = np.linspace(0.0, 1.0, points)
    u = np.tile(space.to_unit(incumbent.stimulus), (points * points, 1))
    grid_x, grid_y = np.meshgrid(axis, axis)  # rows: y, columns: x
    u[:, ix] = grid_x.ravel()
    u[:, iy] = grid_y.ravel()
    mean, sd = model.predict(u, participant_index(state, participant))
    values = [space.from_unit(point) for point in u[:points]]  # the first row: every x
    x_values = tuple(v[x] for v in values)
    y_values = tuple(space.from_unit(u[j * points])[y] for j in range(points))
    shape = (points, points)
    return PosteriorGrid(
        x=x,
        y=y,
        x_values=x_values,
        y_values=y_values,
        mean=tuple(tuple(float(v) for v in row) for row in mean.reshape(shape)),
        sd=tuple(tuple(float(v) for v in row) for row in sd.reshape(shape)),
        held={s: v for s, v in incumbent.stimulus.items() if s not in (x, y)},
        incumbent=incumbent,
        presented=tuple(
            (float(a.stimulus[x]), float(a.stimulus[y]), a.rating) for a in state.history
        ),
    )
