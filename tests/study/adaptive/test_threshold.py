"""The QUEST+ threshold chooser: the questplus posterior, replay, and recovery."""

from __future__ import annotations

import json

import numpy as np
import pytest
import questplus

from backend.study.adaptive import threshold
from backend.study.adaptive.schema import ThresholdSpec
from backend.study.adaptive.simulate import Observer, threshold_session
from backend.study.errors import RatingRejected


def _run(spec: ThresholdSpec, answers: int, seed: int = 4) -> threshold.ThresholdState:
    observer = Observer(0.05, 3.5)
    rng = np.random.default_rng(seed)
    state = threshold.start(spec)
    for _ in range(answers):
        trial = threshold.next_trial(state)
        correct = rng.random() < observer.p_correct(trial.difference)
        state = threshold.update(state, trial, "first" if correct == trial.comparison_first
                                 else "second")
    return state


def test_trial_is_reference_and_comparison_in_random_order(threshold_spec: ThresholdSpec) -> None:
    state = _run(threshold_spec, 12)
    orders = [a.comparison_first for a in state.history]
    assert True in orders and False in orders
    trial = threshold.next_trial(state)
    comparison, reference = (
        (trial.first, trial.second) if trial.comparison_first else (trial.second, trial.first)
    )
    assert reference == {"T_k": 0.15, "J": 0.01, "k_r": 100.0, "T_smax": 0.65}
    assert comparison["T_smax"] == pytest.approx(0.65 + trial.difference, abs=1e-6)
    assert trial.pause_seconds == threshold_spec.threshold.pause_seconds


def test_posterior_equals_questplus_sequential_updates(threshold_spec: ThresholdSpec) -> None:
    state = _run(threshold_spec, 15)
    ours = threshold._quest(state)
    differences, thresholds, slopes = threshold._domains(threshold_spec.model_dump_json())
    reference = questplus.QuestPlusWeibull(
        intensities=differences, thresholds=thresholds, slopes=slopes, lower_asymptotes=[0.5],
        lapse_rates=[threshold_spec.threshold.lapse_rate], responses=["Correct", "Incorrect"],
        stim_scale="linear",
    )
    for answer in state.history:
        reference.update(intensity=answer.difference,
                         response="Correct" if answer.correct else "Incorrect")
    np.testing.assert_allclose(ours.posterior.values, reference.posterior.values, atol=1e-12)
    assert ours.next_intensity == reference.next_intensity


def test_state_round_trips_and_replays(threshold_spec: ThresholdSpec) -> None:
    state = _run(threshold_spec, 10)
    restored = threshold.ThresholdState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert restored == state
    assert threshold.next_trial(restored) == threshold.next_trial(state)
    rebuilt = threshold.start(threshold_spec)
    for answer in state.history:
        trial = threshold.next_trial(rebuilt)
        assert (trial.difference, trial.comparison_first) == (
            answer.difference, answer.comparison_first
        )
        rebuilt = threshold.update(rebuilt, trial, answer.chosen)
    assert rebuilt == state


def test_answer_must_name_an_interval(threshold_spec: ThresholdSpec) -> None:
    state = threshold.start(threshold_spec)
    with pytest.raises(RatingRejected, match="'first' or 'second'"):
        threshold.update(state, threshold.next_trial(state), "left")


def test_forty_trials_recover_the_threshold(threshold_spec: ThresholdSpec) -> None:
    errors = []
    for seed in range(5):
        estimate = threshold_session(threshold_spec, Observer(0.05, 3.5),
                                     np.random.default_rng(seed))
        assert estimate.trials == 40
        assert estimate.threshold_lower <= estimate.threshold <= estimate.threshold_upper
        errors.append(abs(estimate.threshold - 0.05) / 0.05)
    assert sum(e <= 0.25 for e in errors) >= 4
