"""Training answers in the session service (:mod:`backend.store.answers`, docs/experiments.md)."""

from __future__ import annotations

from collections.abc import Mapping

from backend.store import answers, repository
from backend.store.service_core import ServiceCore
from backend.study import inputs
from backend.study.design import ExperimentDesign


class TrainingService(ServiceCore):
    """Answers, feedback and "feel it again" of training sessions."""

    def submit_answers(
        self,
        session_id: str,
        trial_id: str,
        given: Mapping[str, object],
        idempotency_key: str,
        actor: str,
    ) -> answers.AnswersReceipt:
        """Record the answers to the questions of the trial awaiting them (training mode);
        returns after the COMMIT. Retries as :meth:`submit_rating` (see
        :mod:`backend.store.answers`)."""
        key = inputs.idempotency_key(idempotency_key)
        with self._act(session_id, actor, view=False) as act:
            return answers.submit(act, trial_id, given, key)

    def feel_again(self, session_id: str, trial_id: str, actor: str) -> str:
        """Queue an answered practice case to be felt again next, its truth shown; returns the
        new trial's id (:func:`backend.store.answers.again`)."""
        with self._act(session_id, actor, view=False) as act:
            return answers.again(act, trial_id)

    def session_answers(self, session_id: str) -> dict[str, dict[str, answers.AnswerRow]]:
        """The session's answers by trial id, then question id."""
        with self._lock:
            repository.session(self._connection, session_id)
            return answers.by_trial(self._connection, session_id)

    def design_of(self, session_id: str) -> ExperimentDesign:
        """The design stored with the session (its questions, cases and mode)."""
        with self._lock:
            return self._design_of(repository.session(self._connection, session_id))
