"""Small adaptive designs for lab tests, and a deterministic simulated rater."""

from __future__ import annotations

import json
import math
import shutil
import urllib.request
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tests.utils.server import SECRET, LabServer
from tests.utils.waiting import wait_for

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "experiments" / "adaptive_best.toml"
QUICK = "adaptive_quick"


def adaptive_experiments(
    folder: Path, budget: int = 9, initial_trials: int = 4, name: str = QUICK,
    extra: str = "", group: bool = False,
) -> Path:
    """An experiments folder holding the paper's grid design and, in ``adaptive/``, the shipped
    ``adaptive_best.toml`` renamed ``name`` with a smaller budget and Sobol start (in group
    mode if ``group``)."""
    adaptive = folder / "adaptive"
    adaptive.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "experiments" / "crepitus_rating.toml", folder / "crepitus_rating.toml")
    text = SHIPPED.read_text(encoding="utf-8")
    for old, new in (
        ('name = "adaptive_best"', f'name = "{name}"'),
        ("budget = 20", f"budget = {budget}"),
        ("initial_trials = 8", f"initial_trials = {initial_trials}"),
        ('kind = "optimize"', 'kind = "optimize"' + ('\nmode = "group"' if group else "")),
    ):
        assert old in text, old
        text = text.replace(old, new)
    (adaptive / f"{name}.toml").write_text(text + extra, encoding="utf-8")
    return folder


def create_adaptive_session(
    server: LabServer, participant: str = "P01", experiment: str = QUICK
) -> str:
    """POST /api/sessions for the quick design, allowing a minute: the first adaptive session
    after a start may wait for the chooser's import (scikit-learn, seconds on a loaded machine;
    the server loads it in the background from start-up), longer than LabServer's 10 s."""
    request = urllib.request.Request(
        server.url + "/api/sessions",
        data=json.dumps({"experiment": experiment, "participant": participant}).encode(),
        method="POST",
        headers={"Content-Type": "application/json", "Origin": server.url,
                 "Authorization": f"Bearer {SECRET}"},
    )  # fmt: skip
    with urllib.request.urlopen(request, timeout=60) as response:
        assert response.status == 201
        session_id: str = json.loads(response.read())["id"]
    return session_id


def rating_of(params: Mapping[str, float]) -> float:
    """A smooth true surface (best near T_smax 0.85 N·m, J 0.006 kg·m², T_k 0.1 N·m), on the
    paper's scale (1–3, steps of 0.05): the same stimulus always gets the same rating."""
    value = (
        2.6
        - 2.0 * (params["T_smax"] - 0.85) ** 2
        - 0.15 * math.log(params["J"] / 0.006) ** 2
        - 0.1 * math.log(params["T_k"] / 0.1) ** 2
    )
    return min(3.0, max(1.0, round(round(value / 0.05) * 0.05, 2)))


class Lab:
    """One adaptive session on one server, driven as the console and the tablet do."""

    def __init__(
        self, server: LabServer, session_id: str | None = None, key_prefix: str = "crash-test-key"
    ) -> None:
        self.server = server
        self.key_prefix = key_prefix  # two Labs on one server need different idempotency keys
        if session_id is None:
            session_id = create_adaptive_session(server)
        self.sid: str = session_id
        status, code = server.request("POST", f"/api/sessions/{self.sid}/pairing", None, SECRET)
        assert status == 201, code
        status, paired = server.request("POST", "/api/pair", {"code": code["code"]})
        assert status == 200, paired
        self.token: str = paired["token"]
        self.keys = 0

    def session(self) -> Any:
        return self.server.get(f"/api/sessions/{self.sid}", token=SECRET)

    def pending(self) -> dict[str, float]:
        """The next trial's parameters, once the server has chosen it (after the answer's
        commit, on its worker thread)."""
        seen: list[Any] = []

        def chosen() -> bool:
            seen.append(self.session()["current_trial"])
            return seen[-1] is not None and seen[-1]["status"] == "pending"

        assert wait_for(chosen, 30.0, poll_s=0.05), seen[-1]
        params: dict[str, float] = seen[-1]["params"]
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
             "idempotency_key": f"{self.key_prefix}-{self.keys:04d}"},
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
