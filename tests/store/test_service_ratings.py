"""Ratings: validation, idempotency and concurrent submissions."""

import math
import sqlite3
import threading
from pathlib import Path

import pytest

from backend.store.service import SessionService
from backend.study.errors import (
    IdempotencyConflict,
    InvalidInput,
    InvalidTransition,
    NotFound,
    RatingRejected,
)
from backend.study.states import SessionState, TrialStatus
from tests.store.helpers import EXPERIMENTS, run_to_rating


def _ratings_in_db(db_path: Path) -> list[tuple[str, float, str]]:
    with sqlite3.connect(db_path) as connection:
        return connection.execute(
            "SELECT trial_id, value, idempotency_key FROM ratings ORDER BY rating_id"
        ).fetchall()


def test_receipt_after_commit_is_visible_to_another_connection(
    service: SessionService, db_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    receipt = service.submit_rating(view.session_id, tid, 2.45, "key-1", "participant")
    assert not receipt.replayed
    assert receipt.session_state is SessionState.READY
    assert _ratings_in_db(db_path) == [(tid, 2.45, "key-1")]


@pytest.mark.parametrize(
    ("value", "words"),
    [
        (math.nan, "finite"),
        (0.99, "out of range"),
        (0.5, "out of range"),
        (3.01, "out of range"),
        (3.5, "out of range"),
        (2.02, "not on the 0.05 grid"),
        (2.375, "not on the 0.05 grid"),
    ],
)
def test_bad_values_are_refused_and_nothing_is_stored(
    service: SessionService, db_path: Path, value: float, words: str
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    with pytest.raises(RatingRejected, match=words):
        service.submit_rating(view.session_id, tid, value, "key", "participant")
    assert _ratings_in_db(db_path) == []
    assert service.get_session(view.session_id).state is SessionState.AWAITING_RATING
    # the same key is still usable after a refusal: nothing was recorded under it
    assert service.submit_rating(view.session_id, tid, 2.0, "key", "participant").value == 2.0


def test_off_grid_float_noise_is_accepted_and_stored_rounded(
    service: SessionService, db_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    service.submit_rating(view.session_id, tid, 0.1 * 3 + 2.0, "k", "participant")
    assert _ratings_in_db(db_path)[0][1] == 2.3


def test_wrong_trial_is_refused(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    other = view.trials[5].trial_id
    with pytest.raises(InvalidTransition, match=f"trial {other} is pending.*awaiting one is {tid}"):
        service.submit_rating(view.session_id, other, 2.0, "k", "participant")
    with pytest.raises(NotFound, match="no trial 'nope'"):
        service.submit_rating(view.session_id, "nope", 2.0, "k", "participant")


def test_trial_of_another_session_is_not_found(service: SessionService) -> None:
    first = service.create_session("crepitus_rating", "P01", "experimenter")
    second = service.create_session("crepitus_rating", "P02", "experimenter")
    run_to_rating(service, first.session_id)
    tid = run_to_rating(service, second.session_id)
    with pytest.raises(NotFound):
        service.submit_rating(first.session_id, tid, 2.0, "k", "participant")


def test_session_not_awaiting_a_rating_is_refused(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = view.trials[0].trial_id
    with pytest.raises(InvalidTransition, match="created: submit_rating is not allowed"):
        service.submit_rating(view.session_id, tid, 2.0, "k", "participant")
    service.start_trial(view.session_id, "experimenter")
    with pytest.raises(InvalidTransition, match="running: submit_rating is not allowed"):
        service.submit_rating(view.session_id, tid, 2.0, "k", "participant")


def test_completed_session_refuses_ratings(service: SessionService) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    for trial in view.trials[:-1]:
        service.void_trial(view.session_id, trial.trial_id, "skip", "experimenter")
    last = run_to_rating(service, view.session_id)
    receipt = service.submit_rating(view.session_id, last, 3.0, "last", "participant")
    assert receipt.session_state is SessionState.COMPLETED
    with pytest.raises(InvalidTransition, match="completed: submit_rating is not allowed"):
        service.submit_rating(view.session_id, last, 3.0, "another", "participant")


def test_retry_with_same_key_returns_the_same_receipt(
    service: SessionService, db_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    first = service.submit_rating(view.session_id, tid, 1.85, "abc", "participant")
    service.start_trial(view.session_id, "experimenter")  # the session has moved on
    again = service.submit_rating(view.session_id, tid, 1.85, "abc", "participant")
    assert again.replayed
    assert (again.rating_id, again.value, again.recorded_at) == (
        first.rating_id,
        first.value,
        first.recorded_at,
    )
    assert len(_ratings_in_db(db_path)) == 1
    assert [e.action for e in service.audit_log(view.session_id)].count("submit_rating") == 1


@pytest.mark.parametrize("change", ["value", "trial"])
def test_same_key_for_a_different_submission_conflicts(
    service: SessionService, db_path: Path, change: str
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    service.submit_rating(view.session_id, tid, 2.0, "abc", "participant")
    next_tid = run_to_rating(service, view.session_id)
    value, trial = (2.05, tid) if change == "value" else (2.0, next_tid)
    with pytest.raises(IdempotencyConflict, match="'abc' was already used for a different"):
        service.submit_rating(view.session_id, trial, value, "abc", "participant")
    assert len(_ratings_in_db(db_path)) == 1


def test_conflict_message_does_not_show_another_sessions_trial_or_value(
    service: SessionService,
) -> None:
    first = service.create_session("crepitus_rating", "P01", "experimenter")
    second = service.create_session("crepitus_rating", "P02", "experimenter")
    first_trial = run_to_rating(service, first.session_id)
    service.submit_rating(first.session_id, first_trial, 2.35, "shared-key", "participant")
    second_trial = run_to_rating(service, second.session_id)
    with pytest.raises(IdempotencyConflict) as raised:
        service.submit_rating(second.session_id, second_trial, 1.5, "shared-key", "participant")
    message = str(raised.value)
    for secret in (first_trial, first.session_id, "2.35"):
        assert secret not in message
    assert "use a new key" in message


def test_second_rating_of_a_rated_trial_with_a_new_key_is_refused(
    service: SessionService,
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    service.submit_rating(view.session_id, tid, 2.0, "a", "participant")
    run_to_rating(service, view.session_id)
    with pytest.raises(InvalidTransition, match=f"trial {tid} is rated"):
        service.submit_rating(view.session_id, tid, 2.0, "b", "participant")


@pytest.mark.parametrize("key", ["", "x" * 201])
def test_idempotency_key_is_required(service: SessionService, key: str) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    with pytest.raises(InvalidInput, match="idempotency_key"):
        service.submit_rating(view.session_id, tid, 2.0, key, "participant")


def test_concurrent_retries_store_exactly_one_rating(
    service: SessionService, db_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    barrier = threading.Barrier(8)
    receipts = []
    errors: list[BaseException] = []

    def submit() -> None:
        barrier.wait(timeout=30)
        try:
            receipts.append(service.submit_rating(view.session_id, tid, 2.2, "same", "participant"))
        except BaseException as error:  # collected and asserted below
            errors.append(error)

    threads = [threading.Thread(target=submit) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert errors == []
    assert len(receipts) == 8
    assert sum(not r.replayed for r in receipts) == 1
    assert len({r.rating_id for r in receipts}) == 1
    assert len(_ratings_in_db(db_path)) == 1


def test_concurrent_different_keys_one_wins_rest_refused(
    service: SessionService, db_path: Path
) -> None:
    view = service.create_session("crepitus_rating", "P01", "experimenter")
    tid = run_to_rating(service, view.session_id)
    barrier = threading.Barrier(6)
    outcomes: list[str] = []
    lock = threading.Lock()

    def submit(number: int) -> None:
        barrier.wait(timeout=30)
        try:
            service.submit_rating(view.session_id, tid, 2.0, f"key-{number}", "participant")
            result = "ok"
        except InvalidTransition:
            result = "refused"
        with lock:
            outcomes.append(result)

    threads = [threading.Thread(target=submit, args=(n,)) for n in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert sorted(outcomes) == ["ok"] + ["refused"] * 5
    assert len(_ratings_in_db(db_path)) == 1


def test_concurrent_sessions_from_many_threads(db_path: Path) -> None:
    service = SessionService(db_path, EXPERIMENTS)
    sessions = [
        service.create_session("crepitus_rating", f"P{i}", "experimenter") for i in range(4)
    ]
    failures: list[BaseException] = []

    def drive(session_id: str) -> None:
        try:
            for number in range(10):
                tid = run_to_rating(service, session_id)
                service.submit_rating(session_id, tid, 2.0, f"{session_id}-{number}", "participant")
                service.get_session(session_id)
        except BaseException as error:  # collected and asserted below
            failures.append(error)

    threads = [threading.Thread(target=drive, args=(s.session_id,)) for s in sessions]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert failures == []
    for session in service.list_sessions():
        assert session.rated_count == 10
        assert [t.status for t in session.trials[:10]] == [TrialStatus.RATED] * 10
    assert len(_ratings_in_db(db_path)) == 40
    service.close()
