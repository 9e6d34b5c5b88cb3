from __future__ import annotations

import pytest

from backend.api.auth import AuthError, Principal, Role, TokenRegistry, new_secret


def test_without_login_a_missing_token_is_the_experimenter() -> None:
    registry = TokenRegistry("s" * 20, auth_required=False)
    assert registry.resolve(None).role is Role.EXPERIMENTER


def test_with_login_a_missing_or_wrong_token_is_refused() -> None:
    registry = TokenRegistry("s" * 20, auth_required=True)
    with pytest.raises(AuthError, match="login required"):
        registry.resolve(None)
    with pytest.raises(AuthError, match="unknown or expired"):
        registry.resolve("t" * 20)
    assert registry.resolve("s" * 20).role is Role.EXPERIMENTER


def test_participant_tokens_carry_their_session_and_expire() -> None:
    registry = TokenRegistry(new_secret(), auth_required=False)
    token = registry.issue(Principal(Role.PARTICIPANT, "s1", expires_at=100.0))
    assert registry.resolve(token, now=99.0) == Principal(Role.PARTICIPANT, "s1", 100.0)
    with pytest.raises(AuthError):
        registry.resolve(token, now=100.0)
    # An unknown token is refused even when login is off: it is never silently an experimenter.
    with pytest.raises(AuthError):
        registry.resolve(token, now=50.0)


def test_revoke_session_drops_only_that_sessions_tokens() -> None:
    registry = TokenRegistry(new_secret(), auth_required=False)
    a = registry.issue(Principal(Role.PARTICIPANT, "s1"))
    b = registry.issue(Principal(Role.PARTICIPANT, "s2"))
    assert registry.revoke_session("s1") == 1
    with pytest.raises(AuthError):
        registry.resolve(a)
    assert registry.resolve(b).session_id == "s2"


def test_secrets_are_fresh_and_long() -> None:
    first, second = new_secret(), new_secret()
    assert first != second
    assert len(first) >= 20
