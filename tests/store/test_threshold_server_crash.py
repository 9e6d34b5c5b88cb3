"""``kill -9`` of a real ``crepitus serve`` running a threshold session, and a restart, give
exactly the two-interval trials (both stimuli and their order) an uncrashed server gives
(issue 14, items 3 and 4).

As ``test_adaptive_server_crash.py`` for optimize sessions: two servers, side by side, run the
same threshold design with the same deterministic observer
(:func:`tests.utils.threshold_lab.chosen_by`); one undisturbed, one SIGKILLed right after an
answer was acknowledged, while a trial runs, and while the answer is awaited, each time
restarted on the same data folder.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from tests.utils.adaptive_lab import Lab
from tests.utils.server import SECRET, LabServer
from tests.utils.threshold_lab import THRESHOLD_QUICK, chosen_by, threshold_experiments

BUDGET = 6

pytestmark = pytest.mark.slow


class ThresholdLab(Lab):
    """A threshold session driven as the console and the tablet do."""

    def __init__(self, server: LabServer) -> None:
        status, body = server.request(
            "POST", "/api/sessions", {"experiment": THRESHOLD_QUICK, "participant": "P01"}, SECRET
        )
        assert status == 201, body
        super().__init__(server, body["id"])

    def posterior(self) -> Any:
        return self.server.get(f"/api/sessions/{self.sid}/adaptive/posterior", token=SECRET)

    def stimuli(self, trial_id: str) -> tuple[Any, Any, bool]:
        for trial in self.posterior()["trials"]:
            if trial["trial_id"] == trial_id:
                return trial["first"], trial["second"], trial["comparison_first"]
        raise AssertionError(f"trial {trial_id} has no stimuli")

    def pending_stimuli(self) -> tuple[Any, Any, bool]:
        self.pending()  # waits until the next trial is chosen
        return self.stimuli(self.session()["current_trial"]["id"])

    def rate(self, trial: dict[str, Any]) -> None:
        first, second, _ = self.stimuli(trial["id"])
        self.keys += 1
        status, body = self.server.request(
            "POST",
            "/api/participant/ratings",
            {"trial_id": trial["id"], "value": chosen_by(first, second),
             "idempotency_key": f"threshold-crash-key-{self.keys:04d}"},
            self.token,
        )  # fmt: skip
        assert status == 200, body

    def answered(self) -> list[tuple[Any, Any, bool]]:
        return [self.stimuli(t["id"]) for t in self.session()["trials"] if t["status"] == "rated"]


def make_server(root: Path) -> LabServer:
    data = root / "data"
    data.mkdir(parents=True)
    experiments = threshold_experiments(
        root / "experiments", budget=BUDGET, trial_seconds=0.3, pause_seconds=0.1
    )
    return LabServer(data, 0.3, "--experiments", str(experiments))


Outcome = tuple[list[tuple[Any, Any, bool]], Any]


def undisturbed(root: Path) -> Outcome:
    """The whole session on a server never killed: its answered trials and estimate."""
    with make_server(root) as server:
        calm = ThresholdLab(server)
        for _ in range(BUDGET):
            calm.one_trial()
        assert calm.session()["phase"] == "complete"
        return calm.answered(), calm.posterior()["estimate"]


def crashed(root: Path) -> Outcome:
    """The same session on a server SIGKILLed three times and restarted."""
    with make_server(root) as server:
        lab = ThresholdLab(server)
        for _ in range(2):
            lab.one_trial()
        # 1. killed just after an answer was acknowledged: the next trial was already chosen
        planned = lab.pending_stimuli()
        server.kill()
        server.restart()
        assert lab.pending_stimuli() == planned
        lab.one_trial()
        # 2. killed while a trial runs: it is cut and presented again, same stimuli and order
        planned = lab.pending_stimuli()
        lab.start()
        server.kill()
        server.restart()
        again = lab.session()
        assert [t["status"] for t in again["trials"]].count("interrupted") == 1
        assert lab.pending_stimuli() == planned
        lab.one_trial()
        # 3. killed while the answer is awaited: the same trial still awaits it
        lab.start()
        awaited = lab.await_rating()
        server.kill()
        server.restart()
        assert lab.session()["current_trial"]["id"] == awaited["id"]
        lab.rate(lab.session()["current_trial"])
        while lab.session()["phase"] != "complete":
            lab.one_trial()
        return lab.answered(), lab.posterior()["estimate"]


def test_kill_9_and_restart_give_the_two_interval_trials_of_an_uncrashed_server(
    tmp_path: Path,
) -> None:
    # The undisturbed server runs beside the crashed one (its own port and data folder).
    with ThreadPoolExecutor(max_workers=1) as beside:
        calm_run = beside.submit(undisturbed, tmp_path / "calm")
        crashed_answered, crashed_estimate = crashed(tmp_path / "crashed")
        calm_answered, calm_estimate = calm_run.result()
    assert len(calm_answered) == BUDGET
    assert {order for _, _, order in calm_answered} == {True, False}
    assert crashed_answered == calm_answered
    assert crashed_estimate == calm_estimate
