import pytest

from backend.study.errors import InvalidTransition
from backend.study.states import ALLOWED, Action, SessionState, require, require_actor


@pytest.mark.parametrize("action", list(Action))
def test_every_action_is_allowed_somewhere_and_refused_elsewhere(action: Action) -> None:
    allowed = ALLOWED[action]
    assert allowed
    for state in SessionState:
        if state in allowed:
            require(state, action, "s1")
        else:
            with pytest.raises(InvalidTransition, match=f"s1 is {state.value}"):
                require(state, action, "s1")


def test_completed_allows_only_voiding() -> None:
    allowed = {a for a, states in ALLOWED.items() if SessionState.COMPLETED in states}
    assert allowed == {Action.VOID_TRIAL}


def test_message_lists_accepted_states() -> None:
    with pytest.raises(InvalidTransition, match="allowed only when the session is awaiting_rating"):
        require(SessionState.READY, Action.SUBMIT_RATING, "s9")


def test_unknown_actor_is_refused() -> None:
    require_actor("experimenter")
    with pytest.raises(InvalidTransition, match="accepted: experimenter, participant, system"):
        require_actor("admin")
