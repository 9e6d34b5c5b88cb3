"""``kill -9`` of a real ``crepitus serve`` running two participants' group-mode sessions in
turns, and a restart, give exactly the trials an uncrashed server gives (issue 14, item 2).

In group mode each session's next trial is chosen from the pool of both sessions' answers as its
own answer's transaction persisted it (docs/adaptive.md, "Group mode"). Two servers run the same
two sessions (P01 and P02 taking turns on the dummy) with the same simulated rater, side by
side: one undisturbed, one SIGKILLed right after a rating was acknowledged, while a trial runs
and while a rating is awaited, each time restarted on the same data folder. Both sessions must
present the same stimuli in the same order, the pending trials after each restart must be those
planned before the kill, and both must end with the same pools and recommendations
(participant's and group's).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from tests.utils.adaptive_lab import Lab, adaptive_experiments, create_adaptive_session
from tests.utils.server import SECRET, LabServer

BUDGET = 5
GROUP = "adaptive_group"

pytestmark = pytest.mark.slow


def make_server(root: Path) -> LabServer:
    data = root / "data"
    data.mkdir(parents=True)
    experiments = adaptive_experiments(
        root / "experiments", budget=BUDGET, initial_trials=3, name=GROUP, group=True
    )
    return LabServer(data, 0.3, "--experiments", str(experiments))


def two_labs(server: LabServer) -> tuple[Lab, Lab]:
    first = create_adaptive_session(server, "P01", GROUP)
    second = create_adaptive_session(server, "P02", GROUP)
    return Lab(server, first, "group-one"), Lab(server, second, "group-two")


def chooser(lab: Lab) -> Any:
    return lab.server.get(f"/api/sessions/{lab.sid}/adaptive", token=SECRET)


Outcome = tuple[list[list[dict[str, float]]], list[Any]]


def undisturbed(root: Path) -> Outcome:
    """Both sessions in turns on a server never killed: their rated stimuli and choosers."""
    with make_server(root) as server:
        labs = two_labs(server)
        for _ in range(BUDGET):
            for lab in labs:
                lab.one_trial()
        assert [lab.session()["phase"] for lab in labs] == ["complete", "complete"]
        return [lab.rated() for lab in labs], [chooser(lab) for lab in labs]


def crashed(root: Path) -> Outcome:
    """The same on a server SIGKILLed three times and restarted."""
    with make_server(root) as server:
        one, two = two_labs(server)
        one.one_trial()
        two.one_trial()
        one.one_trial()
        # 1. killed just after P01's rating was acknowledged: both next trials already chosen
        planned = (one.pending(), two.pending())
        server.kill()
        server.restart()
        assert (one.pending(), two.pending()) == planned
        two.one_trial()
        # 2. killed while P01's trial runs: it is cut and presented again, same stimulus
        planned = (one.pending(), two.pending())
        one.start()
        server.kill()
        server.restart()
        assert [t["status"] for t in one.session()["trials"]].count("interrupted") == 1
        assert (one.pending(), two.pending()) == planned
        one.one_trial()
        # 3. killed while P02's rating is awaited: the same trial still awaits it
        two.start()
        awaited = two.await_rating()
        server.kill()
        server.restart()
        assert two.session()["current_trial"]["id"] == awaited["id"]
        two.rate(two.session()["current_trial"])
        while two.session()["phase"] != "complete":
            one.one_trial()
            two.one_trial()
        return [one.rated(), two.rated()], [chooser(one), chooser(two)]


def test_kill_9_and_restart_give_the_pooled_trials_of_an_uncrashed_server(
    tmp_path: Path,
) -> None:
    # The undisturbed server runs beside the crashed one (its own port and data folder).
    with ThreadPoolExecutor(max_workers=1) as beside:
        calm_run = beside.submit(undisturbed, tmp_path / "calm")
        crashed_rated, crashed_chooser = crashed(tmp_path / "crashed")
        calm_rated, calm_chooser = calm_run.result()
    assert calm_chooser[1]["pool"] == {"answers": 2 * BUDGET, "participants": 2, "sessions": 2}
    assert crashed_rated == calm_rated
    assert crashed_chooser == calm_chooser
