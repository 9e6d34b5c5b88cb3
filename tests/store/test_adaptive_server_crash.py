"""``kill -9`` of a real ``crepitus serve`` running an adaptive session, and a restart, give
exactly the trials an uncrashed server gives (issue 14, item 4).

Two servers, side by side, run the same adaptive design with the same simulated rater
(:func:`tests.utils.adaptive_lab.rating_of`): one undisturbed, one SIGKILLed three times, right
after a rating was acknowledged, while a trial runs, and while a rating is awaited, each time
restarted on the same data folder. The crashed one must present the same stimuli in the same
order (a cut trial is presented again), the pending trial after each restart must be the one
planned before the kill, and both must end with the same recommendation.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from tests.utils.adaptive_lab import Lab, adaptive_experiments
from tests.utils.server import LabServer

BUDGET = 9

pytestmark = pytest.mark.slow


def make_server(root: Path) -> LabServer:
    data = root / "data"
    data.mkdir(parents=True)
    experiments = adaptive_experiments(root / "experiments", budget=BUDGET, initial_trials=4)
    return LabServer(data, 0.3, "--experiments", str(experiments))


def undisturbed(root: Path) -> tuple[list[dict[str, float]], Any]:
    """The whole session on a server never killed: its rated stimuli and recommendation."""
    with make_server(root) as server:
        calm = Lab(server)
        for _ in range(BUDGET):
            calm.one_trial()
        assert calm.session()["phase"] == "complete"
        return calm.rated(), calm.recommendation()


def crashed(root: Path) -> tuple[list[dict[str, float]], Any]:
    """The same session on a server SIGKILLed three times and restarted."""
    with make_server(root) as server:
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
        return lab.rated(), lab.recommendation()


def test_kill_9_and_restart_give_the_trials_of_an_uncrashed_server(tmp_path: Path) -> None:
    # The undisturbed server runs beside the crashed one (its own port and data folder).
    with ThreadPoolExecutor(max_workers=1) as beside:
        calm_run = beside.submit(undisturbed, tmp_path / "calm")
        crashed_rated, crashed_best = crashed(tmp_path / "crashed")
        calm_rated, calm_best = calm_run.result()
    assert len(calm_rated) == BUDGET
    assert crashed_rated == calm_rated
    assert crashed_best == calm_best
