"""Threshold designs as lab sessions (issue 14, items 3 and 4): the design the session engine
runs for ``kind = "threshold"``.

A :class:`ThresholdDesign` is, like :class:`~backend.study.adaptive.lab.AdaptiveDesign`, an
:class:`ExperimentDesign` *shell*:

- its one "factor" is the discriminated parameter at the reference and at the largest
  comparison (reference + ``max_difference``), so the API's torque check and the model check of
  both ends apply unchanged (every comparison lies between them);
- its scale is the two-interval answer: 1 = "the first interval", 2 = "the second", so the
  answer travels the rating's idempotent path (the participant screen's pending answer, the
  rating's transaction) unchanged, and :func:`chosen_of` reads it back;
- ``trial_count`` is the budget; ``protocol.interrupted = "repeat"`` (a cut trial is presented
  again next, the same stimuli in the same order);
- ``protocol.trial_seconds`` is the whole two-interval trial: interval + pause + interval,
  each interval ``trial_seconds`` of the file (:attr:`ThresholdDesign.interval_seconds`).

Pure (no clock, no I/O); nothing here imports ``questplus``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

from backend.study.adaptive.schema import ThresholdSpec
from backend.study.design import ExperimentDesign
from backend.study.schema import AnchorSpec, ExperimentSpec, ProtocolSpec, ScaleSpec

#: The answer's value on the shell scale: the first interval, the second interval.
FIRST: Final = 1.0
SECOND: Final = 2.0

#: The question each ``threshold.question`` asks after both intervals.
QUESTIONS: Final = {
    "stronger": "Which was stronger?",
    "more_like_crepitus": "Which felt more like crepitus?",
}


@dataclass(frozen=True, slots=True)
class ThresholdDesign(ExperimentDesign):
    """A ``threshold`` design run as a session (see the module docstring).

    Attributes:
        threshold: the validated threshold design (parameter, reference, QUEST+ options).
    """

    threshold: ThresholdSpec = field(kw_only=True)

    @property
    def kind(self) -> str:
        return "threshold"

    @property
    def trial_count(self) -> int:
        """The budget: the number of two-interval answers."""
        return self.threshold.budget

    @property
    def interval_seconds(self) -> float:
        """The length of each interval [s] (the file's ``trial_seconds``)."""
        return self.threshold.trial_seconds

    @property
    def pause_seconds(self) -> float:
        """The pause between the intervals [s]."""
        return self.threshold.threshold.pause_seconds

    @property
    def question(self) -> str:
        """The question asked after both intervals."""
        return QUESTIONS[self.threshold.threshold.question]

    def to_json(self) -> str:
        return self.threshold.model_dump_json()


def chosen_of(value: float) -> Literal["first", "second"]:
    """The interval an answer on the shell scale names (1 first, 2 second)."""
    return "first" if value == FIRST else "second"


def threshold_design(spec: ThresholdSpec, source: str) -> ThresholdDesign:
    """The session design of ``spec`` (its shell grid built and both ends checked).

    Raises:
        DesignError: the reference or the largest comparison is not a valid model.
    """
    options = spec.threshold
    shell = ExperimentSpec(
        name=spec.name,
        version=spec.version,
        title=spec.title,
        description=spec.description,
        protocol=ProtocolSpec(
            sets=1,
            method="random",
            trial_seconds=2 * spec.trial_seconds + options.pause_seconds,
            early_end=True,
            interrupted="repeat",
        ),
        factors={
            options.parameter: [options.reference, options.reference + options.max_difference]
        },
        fixed=dict(spec.fixed),
        scale=ScaleSpec(
            min=FIRST,
            max=SECOND,
            step=1.0,
            anchors=[
                AnchorSpec(value=FIRST, text="the first interval"),
                AnchorSpec(value=SECOND, text="the second interval"),
            ],
        ),
    )
    built = ExperimentDesign.from_json(shell.model_dump_json(), source)
    return ThresholdDesign(
        spec=built.spec,
        source=source,
        combinations=built.combinations,
        scale=built.scale,
        models=built.models,
        levels=built.levels,
        threshold=spec,
    )
