"""Training mode through the API (issue 13): answers to a case set's questions, practice
feedback, errors naming the field, and an exam whose truth no participant payload carries."""

from __future__ import annotations

import json
import uuid
from typing import Any

from fastapi.testclient import TestClient

from backend.store.public import read_answers
from backend.study.design import load_design
from tests.utils.factories import REPO, pair_participant, trial_running
from tests.utils.waiting import wait_for

CREPITUS = load_design(REPO / "experiments" / "training_crepitus.toml")


def _session(client: TestClient, mode: str | None = None, participant: str = "T01") -> str:
    body: dict[str, Any] = {"experiment": "training_crepitus", "participant": participant}
    if mode is not None:
        body["mode"] = mode
    response = client.post("/api/sessions", json=body)
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def _run_trial(client: TestClient, sid: str) -> dict[str, Any]:
    """Start the next trial and wait for it to await answers; a trial the loaded machine cut
    (re-queued by the experiment's policy) is started again, after its fault is cleared."""
    for _ in range(5):
        started = client.post(f"/api/sessions/{sid}/trials/start")
        assert started.status_code == 200, started.text
        trial: dict[str, Any] = started.json()["current_trial"]

        def settled(trial_id: str = trial["id"]) -> bool:
            if trial_running(client, sid):  # its end cannot have been stored yet
                return False
            status = _trial(client, sid, trial_id)["status"]
            return bool(status in ("awaiting_rating", "interrupted"))

        assert wait_for(settled, 10.0, poll_s=0.02)
        if _trial(client, sid, trial["id"])["status"] == "awaiting_rating":
            return trial
        # a stall long enough for the device's watchdog latches a fault: clear it, as the
        # experimenter does, before the trial is run again
        assert client.post("/api/device/faults/clear").status_code == 200
        assert wait_for(lambda: not client.get("/api/device").json()["faults"], 10.0, 0.02)
    raise AssertionError("five trials in a row were cut")


def _trial(client: TestClient, sid: str, trial_id: str) -> dict[str, Any]:
    trials = client.get(f"/api/sessions/{sid}").json()["trials"]
    (found,) = [t for t in trials if t["id"] == trial_id]
    return dict(found)


def _combination(client: TestClient, sid: str, trial_id: str) -> int:
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    view = runtime.service.get_session(sid)
    (trial,) = [t for t in view.trials if t.trial_id == trial_id]
    return int(trial.combination)


def _post(
    client: TestClient, who: dict[str, str], trial_id: str, answers: object, key: str | None = None
) -> Any:
    return client.post(
        "/api/participant/answers",
        json={"trial_id": trial_id, "answers": answers, "idempotency_key": key or uuid.uuid4().hex},
        headers=who,
    )


def test_bad_answers_are_refused_naming_the_field(client: TestClient) -> None:
    sid = _session(client)
    who = pair_participant(client, sid)
    trial_id = _run_trial(client, sid)["id"]
    cases: list[tuple[object, str, str]] = [
        ({"crepitus": "present", "smell": "x"}, "answers.smell", "does not ask"),
        ({"crepitus": "maybe"}, "answers.crepitus", "'maybe' is not an option"),
        ({"crepitus": "present", "where": [1.2, 0.4]}, "answers.where", "greater than hi"),
        ({"crepitus": "present", "where": [0.1, 3.0]}, "answers.where", "outside the joint"),
        ({"crepitus": "present", "direction": "sideways"}, "answers.direction", "not an option"),
        ({"where": [0.1, 0.2]}, "answers", "'crepitus' (choice) is not answered"),
    ]
    for answers, field, words in cases:
        response = _post(client, who, trial_id, answers)
        assert response.status_code == 422, response.text
        body = response.json()
        assert body["detail"].startswith(f"{field}:"), body
        assert words in body["detail"], body
        assert body["accepted"], body
    # Nothing was stored by the refusals; a good submission is.
    ok = _post(client, who, trial_id, {"crepitus": "absent"})
    assert ok.status_code == 200, ok.text
    assert ok.json() == {
        "trial_id": trial_id,
        "answers": {"crepitus": "absent"},
        "saved": True,
        "duplicate": False,
    }


def test_a_retried_submission_is_stored_once_and_a_changed_one_conflicts(
    client: TestClient,
) -> None:
    sid = _session(client)
    who = pair_participant(client, sid)
    trial_id = _run_trial(client, sid)["id"]
    answers = {"crepitus": "present", "where": [0.5, 1.25], "direction": "flexion"}
    first = _post(client, who, trial_id, answers, key="key-00000001")
    again = _post(client, who, trial_id, answers, key="key-00000001")
    assert first.status_code == again.status_code == 200
    assert (first.json()["duplicate"], again.json()["duplicate"]) == (False, True)
    changed = _post(client, who, trial_id, {**answers, "direction": "both"}, key="key-00000001")
    assert changed.status_code == 409, changed.text
    # One audit entry, the answers in it; the rating route refuses a session with questions.
    audit = client.get(f"/api/sessions/{sid}/audit").json()
    assert [a["action"] for a in audit].count("submit_answers") == 1
    rating = client.post(
        "/api/participant/ratings",
        headers=who,
        json={"trial_id": trial_id, "value": 2.0, "idempotency_key": uuid.uuid4().hex},
    )
    assert rating.status_code == 409 and "asks questions" in rating.json()["detail"]


def test_practice_shows_the_truth_of_the_case_just_answered(client: TestClient) -> None:
    sid = _session(client)
    who = pair_participant(client, sid)
    trial = _run_trial(client, sid)
    state = client.get("/api/participant/state", headers=who).json()
    assert state["training"]["feedback"] is None
    assert [q["id"] for q in state["training"]["questions"]] == [
        "crepitus",
        "where",
        "direction",
        "note",
    ]
    assert _post(client, who, trial["id"], {"crepitus": "present"}).status_code == 200
    after = client.get("/api/participant/state", headers=who).json()["training"]
    # The truth is the case's, as the file says (the trial's combination indexes the cases).
    case = CREPITUS.spec.cases[_combination(client, sid, trial["id"])]
    results = {r["question_id"]: r for r in after["feedback"]}
    assert results["crepitus"]["truth"] == case.truth["crepitus"]
    assert results["crepitus"]["correct"] == (case.truth["crepitus"] == "present")
    if "direction" in case.truth:  # a blank answer to a question with a truth is wrong
        assert results["direction"]["correct"] is False
    assert after["feedback_trial_number"] == _trial(client, sid, trial["id"])["overall_index"]
    # The experimenter's view names the case (the participant's never does: exam test below).
    assert _trial(client, sid, trial["id"])["case"] == case.id


def _texts(payload: object) -> str:
    return json.dumps(payload, sort_keys=True)


def test_an_exam_shows_no_truth_before_its_end_then_a_score(client: TestClient) -> None:
    sid = _session(client, mode="exam", participant="T02")
    who = pair_participant(client, sid)
    seen: list[str] = []
    expected_right = 0
    for number in range(CREPITUS.trial_count):
        trial = _run_trial(client, sid)
        seen.append(_texts(client.get("/api/participant/state", headers=who).json()))
        case = CREPITUS.spec.cases[_combination(client, sid, trial["id"])]
        answer = "present" if number % 3 else "absent"  # some right, some wrong
        expected_right += answer == case.truth["crepitus"]
        ack = _post(client, who, trial["id"], {"crepitus": answer})
        assert ack.status_code == 200, ack.text
        seen.append(_texts(ack.json()))
        if number < CREPITUS.trial_count - 1:
            seen.append(_texts(client.get("/api/participant/state", headers=who).json()))
    for payload in seen:
        assert '"truth"' not in payload and "0.5, 1.3" not in payload, payload
        assert '"feedback": null' in payload or '"answers"' in payload, payload
        assert '"score": null' in payload or '"answers"' in payload, payload
        assert "crepitus-" not in payload and "preset" not in payload, payload
    final = client.get("/api/participant/state", headers=who).json()
    assert final["phase"] == "done"
    scores = {s["type"]: s for s in final["training"]["score"]}
    assert scores["choice"]["n"] == CREPITUS.trial_count
    assert scores["choice"]["correct"] == expected_right
    # where / direction: blank on every case with crepitus (6 of 10), so all wrong
    assert (scores["range"]["n"], scores["range"]["correct"]) == (6, 0)
    assert final["training"]["feedback"] is None  # an exam never shows per-case truth


def test_practice_can_feel_a_case_again_with_its_truth_and_an_exam_cannot(
    client: TestClient,
) -> None:
    sid = _session(client)
    who = pair_participant(client, sid)
    first = _run_trial(client, sid)
    early = client.post("/api/participant/again", json={"trial_id": first["id"]}, headers=who)
    assert early.status_code == 409 and "only an answered case" in early.json()["detail"]
    assert _post(client, who, first["id"], {"crepitus": "absent"}).status_code == 200
    state = client.get("/api/participant/state", headers=who).json()["training"]
    assert state["can_feel_again"] is True
    again = client.post("/api/participant/again", json={"trial_id": first["id"]}, headers=who)
    assert again.status_code == 200, again.text
    twice = client.post("/api/participant/again", json={"trial_id": first["id"]}, headers=who)
    assert twice.status_code == 409
    # The next trial is the same case; while it runs the screen has its truth.
    repeat = _run_trial(client, sid)
    assert repeat["id"] == again.json()["trial_id"]
    case = CREPITUS.spec.cases[_combination(client, sid, first["id"])]
    assert _combination(client, sid, repeat["id"]) == _combination(client, sid, first["id"])
    during = client.get("/api/participant/state", headers=who).json()["training"]
    truths = {r["question_id"]: r["truth"] for r in during["again_truth"]}
    assert truths["crepitus"] == case.truth["crepitus"]
    answered = _post(client, who, repeat["id"], {"crepitus": str(case.truth["crepitus"])})
    assert answered.status_code == 200
    # The case felt again counts in no score and no export row.
    score = client.get("/api/participant/state", headers=who).json()["training"]["score"]
    assert {s["type"]: s["n"] for s in score}["choice"] == 1
    runtime = client.app.state.runtime  # type: ignore[attr-defined]
    rows = read_answers(runtime.service.db_path)
    assert {r["trial_id"] for r in rows} == {first["id"]}
    # An exam refuses it.
    exam = _session(client, mode="exam", participant="T03")
    exam_who = pair_participant(client, exam)
    trial = _run_trial(client, exam)
    assert _post(client, exam_who, trial["id"], {"crepitus": "absent"}).status_code == 200
    refused = client.post("/api/participant/again", json={"trial_id": trial["id"]},
                          headers=exam_who)
    assert refused.status_code == 409 and "only in practice" in refused.json()["detail"]
    exam_state = client.get("/api/participant/state", headers=exam_who).json()["training"]
    assert exam_state["can_feel_again"] is False and exam_state["again_truth"] is None
