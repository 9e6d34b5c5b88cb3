"""The state machine as a pure function, tested without SQLite (examples and properties)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.study.errors import InvalidTransition
from backend.study.states import ALLOWED, Action, SessionState, TrialStatus
from backend.study.transitions import SessionFacts, TrialFacts, decide

S, T = SessionState, TrialStatus


def test_start_end_rate_walk_the_session_through_its_states() -> None:
    start = decide(Action.START_TRIAL, SessionFacts("s1", S.CREATED), TrialFacts("t1", T.PENDING))
    assert (start.state, start.trial_status) == (S.RUNNING, T.RUNNING)
    assert start.before == {"state": S.CREATED, "trial_status": T.PENDING}
    end = decide(Action.END_TRIAL, SessionFacts("s1", S.RUNNING), TrialFacts("t1", T.RUNNING))
    assert (end.state, end.trial_status) == (S.AWAITING_RATING, T.AWAITING_RATING)
    facts = SessionFacts("s1", S.AWAITING_RATING, awaiting_trial="t1")
    rated = decide(Action.SUBMIT_RATING, facts, TrialFacts("t1", T.AWAITING_RATING))
    assert (rated.state, rated.trial_status) == (S.READY, T.RATED)
    last = decide(
        Action.SUBMIT_RATING, facts, TrialFacts("t1", T.AWAITING_RATING), others_pending=False
    )
    assert last.state is S.COMPLETED


def test_refusals_say_what_is_wrong() -> None:
    with pytest.raises(InvalidTransition, match="s1 has no running trial to end"):
        decide(Action.END_TRIAL, SessionFacts("s1", S.RUNNING), None)
    with pytest.raises(InvalidTransition, match=r"trial t5 is pending.*awaiting one is t1"):
        decide(
            Action.SUBMIT_RATING,
            SessionFacts("s1", S.AWAITING_RATING, awaiting_trial="t1"),
            TrialFacts("t5", T.PENDING),
        )
    with pytest.raises(InvalidTransition, match="t2 is interrupted; only awaiting_rating, pending"):
        decide(Action.VOID_TRIAL, SessionFacts("s1", S.READY), TrialFacts("t2", T.INTERRUPTED))
    with pytest.raises(InvalidTransition, match="rated; only interrupted or voided"):
        decide(Action.REPEAT_TRIAL, SessionFacts("s1", S.READY), TrialFacts("t2", T.RATED))


def test_pause_remembers_and_resume_returns() -> None:
    paused = decide(Action.PAUSE, SessionFacts("s1", S.AWAITING_RATING))
    assert (paused.state, paused.paused_from) == (S.PAUSED, S.AWAITING_RATING)
    resumed = decide(Action.RESUME, SessionFacts("s1", S.PAUSED, S.AWAITING_RATING))
    assert (resumed.state, resumed.paused_from) == (S.AWAITING_RATING, None)


def test_voiding_the_awaited_trial_while_paused_moves_the_resume_target() -> None:
    outcome = decide(
        Action.VOID_TRIAL,
        SessionFacts("s1", S.PAUSED, S.AWAITING_RATING),
        TrialFacts("t1", T.AWAITING_RATING),
    )
    assert (outcome.state, outcome.paused_from, outcome.trial_status) == (
        S.PAUSED,
        S.READY,
        T.VOIDED,
    )


@given(
    action=st.sampled_from(list(Action)),
    state=st.sampled_from(list(SessionState)),
    paused_from=st.sampled_from([S.CREATED, S.READY, S.AWAITING_RATING]),
    status=st.none() | st.sampled_from(list(TrialStatus)),
    others_pending=st.booleans(),
)
def test_every_outcome_is_consistent(
    action: Action,
    state: SessionState,
    paused_from: SessionState | None,
    status: TrialStatus | None,
    others_pending: bool,
) -> None:
    session = SessionFacts("s1", state, paused_from if state is S.PAUSED else None)
    trial = None if status is None else TrialFacts("t1", status)
    try:
        outcome = decide(action, session, trial, others_pending=others_pending)
    except InvalidTransition:
        return
    assert state in ALLOWED[action]  # nothing is allowed outside its states
    assert (outcome.paused_from is not None) == (outcome.state is S.PAUSED)
    assert outcome.before["state"] == state and outcome.after["state"] == outcome.state
    assert (outcome.state is S.RUNNING) == (action is Action.START_TRIAL) or state is S.RUNNING
    if outcome.state is S.COMPLETED and state is not S.COMPLETED:
        assert not others_pending
    if outcome.trial_status is not None:
        assert outcome.after["trial_status"] == outcome.trial_status


@dataclass
class Model:
    """An in-memory session driven only through :func:`decide`."""

    state: SessionState = S.CREATED
    paused_from: SessionState | None = None
    trials: list[TrialStatus] = field(default_factory=lambda: [T.PENDING] * 4)

    def facts(self) -> SessionFacts:
        return SessionFacts("s", self.state, self.paused_from)

    def index_of(self, *statuses: TrialStatus) -> int | None:
        return next((i for i, s in enumerate(self.trials) if s in statuses), None)

    def others_pending(self, index: int | None) -> bool:
        return any(s is T.PENDING for i, s in enumerate(self.trials) if i != index)

    def act(self, action: Action, pick: int) -> None:
        if action is Action.START_TRIAL:
            index = self.index_of(T.PENDING)
        elif action in (Action.END_TRIAL, Action.INTERRUPT_TRIAL, Action.SUBMIT_RATING):
            index = self.index_of(T.RUNNING, T.AWAITING_RATING)
        else:
            index = pick % len(self.trials)
        trial = None if index is None else TrialFacts(str(index), self.trials[index])
        outcome = decide(action, self.facts(), trial, others_pending=self.others_pending(index))
        if outcome.trial_status is not None and index is not None:
            self.trials[index] = outcome.trial_status
        if action in (Action.INTERRUPT_TRIAL, Action.REPEAT_TRIAL):
            self.trials.append(T.PENDING)  # the re-queued attempt
        self.state, self.paused_from = outcome.state, outcome.paused_from


@settings(max_examples=300)
@given(st.lists(st.tuples(st.sampled_from(list(Action)), st.integers(0, 50)), max_size=60))
def test_any_sequence_of_actions_keeps_session_and_trials_in_step(
    steps: list[tuple[Action, int]],
) -> None:
    model = Model()
    for action, pick in steps:
        try:
            model.act(action, pick)
        except InvalidTransition:
            continue
        running = model.trials.count(T.RUNNING)
        awaiting = model.trials.count(T.AWAITING_RATING)
        assert running + awaiting <= 1  # at most one open trial
        effective = model.paused_from if model.state is S.PAUSED else model.state
        assert (running == 1) == (model.state is S.RUNNING)
        assert (awaiting == 1) == (effective is S.AWAITING_RATING)
        if effective is S.COMPLETED:
            assert T.PENDING not in model.trials
        if effective in (S.READY, S.CREATED):
            assert running + awaiting == 0
