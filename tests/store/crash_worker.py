"""A scripted session driven through SessionService, for the SIGKILL crash test.

Usage: ``python -m tests.store.crash_worker DB EXPERIMENTS SESSION_ID``. Prints ``READY <id>``
once the service is open, then ``ACK <trial_id> <value>`` after each ``submit_rating`` returns
(i.e. after its commit), flushing each line, ``REPLAY <trial_id>`` after re-submitting the last
stored rating with its key (a client retry; it must be replayed, not stored again), and ``DONE``
when the session is completed. The parent kills it with SIGKILL at random moments and restarts
it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from backend.store.service import SessionService
from backend.study.states import SessionState, TrialStatus


def rating_for(trial_id: str) -> float:
    """A deterministic on-grid rating per trial, so the parent can check values."""
    return round(1.0 + (sum(trial_id.encode()) % 41) * 0.05, 2)


def main() -> int:
    db_path, experiments, session_id = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    service = SessionService(db_path, experiments)
    view = service.get_session(session_id)
    print(f"READY {view.state.value}", flush=True)
    rated = [t for t in view.trials if t.status is TrialStatus.RATED]
    if rated:
        # A client whose acknowledgement was lost in the crash retries its last submission.
        last = rated[-1].trial_id
        retry = service.submit_rating(
            session_id, last, rating_for(last), f"key-{last}", "participant"
        )
        if not retry.replayed or retry.value != rating_for(last):
            raise RuntimeError(f"retry of {last} was not replayed: {retry}")
        print(f"REPLAY {last}", flush=True)
    while True:
        view = service.get_session(session_id)
        if view.state is SessionState.COMPLETED:
            print("DONE", flush=True)
            return 0
        if view.state in (SessionState.CREATED, SessionState.READY):
            service.start_trial(session_id, "experimenter")
        elif view.state is SessionState.RUNNING:
            service.end_trial(session_id, "experimenter")
        elif view.state is SessionState.AWAITING_RATING:
            assert view.current_trial is not None
            trial_id = view.current_trial.trial_id
            value = rating_for(trial_id)
            receipt = service.submit_rating(
                session_id, trial_id, value, f"key-{trial_id}", "participant"
            )
            print(f"ACK {receipt.trial_id} {receipt.value}", flush=True)
        else:
            raise RuntimeError(f"unexpected state {view.state}")


if __name__ == "__main__":
    sys.exit(main())
