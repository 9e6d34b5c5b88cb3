"""``kill -9`` of a real ``crepitus serve`` running an adaptive session, and a restart, give
exactly the trials an uncrashed server gives (issue 14, item 4).

Two servers run the same adaptive design with the same simulated rater
(:func:`tests.utils.adaptive_lab.rating_of`): one undisturbed, one SIGKILLed three times, right
after a rating was acknowledged, while a trial runs, and while a rating is awaited, each time
restarted on the same data folder. The crashed one must present the same stimuli in the same
order (a cut trial is presented again), the pending trial after each restart must be the one
planned before the kill, and both must end with the same recommendation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.utils.adaptive_lab import QUICK, adaptive_experiments, rating_of
from tests.utils.server import SECRET, LabServer
from tests.utils.waiting import wait_for

BUDGET = 9

pytestmark = pytest.mark.slow


class Lab:
    """One adaptive session on one server, driven as the console and the tablet do."""

    def __init__(self, server: LabServer) -> None:
        self.server = server
        status, body = server.request(
            "POST", "/api/sessions", {"experiment": QUICK, "participant": "P01"}, SECRET
        )
        assert status == 201, body
        self.sid: str = body["id"]
        status, code = server.request("POST", f"/api/sessions/{self.sid}/pairing", None, SECRET)
        assert status == 201, code
        status, paired = server.request("POST", "/api/pair", {"code": code["code"]})
        assert status == 200, paired
        self.token: str = paired["token"]
        self.keys = 0

    def session(self) -> Any:
        return self.server.get(f"/api/sessions/{self.sid}", token=SECRET)

    def pending(self) -> dict[str, float]:
        current = self.session()["current_trial"]
        assert current is not None and current["status"] == "pending", current
        params: dict[str, float] = current["params"]
        return params

    def start(self) -> None:
        status, body = self.server.request(
            "POST", f"/api/sessions/{self.sid}/trials/start", None, SECRET
        )
        assert status == 200, body

    def await_rating(self) -> dict[str, Any]:
        seen: list[Any] = []

        def asked() -> bool:
            seen.append(self.session())
            return bool(seen[-1]["phase"] == "awaiting_rating")

        assert wait_for(asked, 30.0, poll_s=0.05), seen[-1]["phase"]
        trial: dict[str, Any] = seen[-1]["current_trial"]
        return trial

    def rate(self, trial: dict[str, Any]) -> None:
        self.keys += 1
        status, body = self.server.request(
            "POST",
            "/api/participant/ratings",
            {"trial_id": trial["id"], "value": rating_of(trial["params"]),
             "idempotency_key": f"crash-test-key-{self.keys:04d}"},
            self.token,
        )  # fmt: skip
        assert status == 200, body

    def one_trial(self) -> None:
        self.start()
        self.rate(self.await_rating())

    def rated(self) -> list[dict[str, float]]:
        return [t["params"] for t in self.session()["trials"] if t["status"] == "rated"]

    def recommendation(self) -> Any:
        return self.server.get(f"/api/sessions/{self.sid}/adaptive", token=SECRET)[
            "recommendation"
        ]


def make_server(root: Path) -> LabServer:
    data = root / "data"
    data.mkdir(parents=True)
    experiments = adaptive_experiments(root / "experiments", budget=BUDGET, initial_trials=4)
    return LabServer(data, 0.3, "--experiments", str(experiments))


def test_kill_9_and_restart_give_the_trials_of_an_uncrashed_server(tmp_path: Path) -> None:
    with make_server(tmp_path / "calm") as server:
        calm = Lab(server)
        for _ in range(BUDGET):
            calm.one_trial()
        assert calm.session()["phase"] == "complete"
        calm_rated, calm_best = calm.rated(), calm.recommendation()
    assert len(calm_rated) == BUDGET

    with make_server(tmp_path / "crashed") as server:
        lab = Lab(server)
        for _ in range(2):
            lab.one_trial()
        # 1. killed just after a rating was acknowledged: the next trial was already chosen
        planned = lab.pending()
        server.kill()
        server.restart()
        assert lab.pending() == planned
        lab.one_trial()
        # 2. killed while a trial runs: it is cut and presented again, same stimulus
        planned = lab.pending()
        lab.start()
        server.kill()
        server.restart()
        again = lab.session()
        assert [t["status"] for t in again["trials"]].count("interrupted") == 1
        assert lab.pending() == planned
        lab.one_trial()
        # 3. killed while the rating is awaited: the same trial still awaits it
        lab.start()
        awaited = lab.await_rating()
        server.kill()
        server.restart()
        assert lab.session()["current_trial"]["id"] == awaited["id"]
        lab.rate(lab.session()["current_trial"])
        while lab.session()["phase"] != "complete":
            lab.one_trial()
        crashed_rated, crashed_best = lab.rated(), lab.recommendation()
    assert crashed_rated == calm_rated
    assert crashed_best == calm_best
