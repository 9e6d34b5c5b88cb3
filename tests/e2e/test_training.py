"""Training mode in real Chromium against real uvicorn (issue 13): a trainee's 10-case practice
session with feedback after every case, a reload mid-case that resumes at the same case and the
answers export; and an exam whose truth reaches no payload the trainee's token can before the
end, then the score."""

from __future__ import annotations

import csv
import json
import re
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, Response, WebSocket, expect

from backend.study.design import load_design
from backend.study.scoring import AGAIN_REASON
from tests.e2e.pages import create_session, open_console, open_participant, soon, start_trial
from tests.utils.browser import screenshot
from tests.utils.server import SECRET, LabServer

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
CREPITUS = load_design(REPO / "experiments" / "training_crepitus.toml")


def _current_trial_id(server: LabServer, session_id: str) -> str:
    """The trial awaiting answers, from the experimenter's view of the session."""
    trial = server.get(f"/api/sessions/{session_id}", token=SECRET)["current_trial"]
    return str(trial["id"])


def _trials(server: LabServer, session_id: str) -> list[Any]:
    trials: list[Any] = server.get(f"/api/sessions/{session_id}", token=SECRET)["trials"]
    return trials


def _answer(participant: Page, truth: dict[str, Any], right: bool) -> None:
    """Answer the crepitus question right or wrong; where and direction as the truth says."""
    soon(expect(participant.locator("#questions")).to_be_visible)
    expect(participant.locator("#answers-submit")).to_be_disabled()  # nothing pre-selected
    present = truth["crepitus"] == "present"
    said = "present" if present == right else "absent"
    participant.click(f'[data-question="crepitus"] button[data-option="{said}"]')
    if said == "present" and "where" in truth:
        participant.locator("#q-where-lo").fill(f"{truth['where'][0]:.2f}")
        participant.locator("#q-where-hi").fill(f"{truth['where'][1]:.2f}")
        participant.click(f'[data-question="direction"] button[data-option="{truth["direction"]}"]')
    participant.click("#answers-submit")


def test_a_trainee_completes_a_ten_case_practice_session(
    browser: Browser, server: LabServer
) -> None:
    console = open_console(browser, server)
    participant = open_participant(
        browser, server, create_session(console, "TR01", "training_crepitus")
    )
    session_id = server.get("/api/sessions", token=SECRET)[0]["id"]
    runtime_cases = []
    offset = 0  # positions added by the case felt again
    for number in range(1, CREPITUS.trial_count + 1):
        start_trial(console)
        soon(expect(participant.locator("#questions")).to_be_visible)
        expect(participant.locator("#questions-title")).to_have_text(
            f"Case {number + offset} of 10"
        )
        combination = _combination(server, _current_trial_id(server, session_id))
        case = CREPITUS.spec.cases[combination]
        runtime_cases.append(case.id)
        if number == 6:  # a reload mid-case resumes at the same case, nothing chosen
            participant.click('[data-question="crepitus"] button[data-option="absent"]')
            participant.reload()
            soon(expect(participant.locator("#questions")).to_be_visible)
            expect(participant.locator("#questions-title")).to_have_text("Case 7 of 10")
            expect(participant.locator("#answers-submit")).to_be_disabled()
        right = number % 4 != 0
        _answer(participant, dict(case.truth), right)
        # Feedback after each case: the truth and right/wrong per question.
        last = number == CREPITUS.trial_count  # the last case's answer shows on the done screen
        feedback = participant.locator("#done-feedback" if last else "#feedback")
        soon(expect(feedback).to_be_visible)
        expect(feedback).to_contain_text(f"Case {number + offset}: the answer")
        verdict = feedback.locator('[data-result="crepitus"]')
        expect(verdict.locator(".truth")).to_have_text(str(case.truth["crepitus"]))
        expect(verdict.locator(".verdict")).to_have_text("✓ right" if right else "✗ wrong")
        if number == 1:
            screenshot(participant, "training_practice_feedback")
            answered = expect(console.locator("#rating-state")).to_have_text
            soon(answered, "Trial 1: answered", timeout=5_000)
        if number == 2:  # feel it again: the same case next, its truth shown, counted nowhere
            participant.click("#again")
            expect(participant.locator("#waiting-text")).to_contain_text("comes again next")
            start_trial(console)
            # The trial screen shows the truth too, but only for the test server's 0.3 s trial;
            # the questions screen shows it above the answers it fills in, for as long as needed.
            soon(expect(participant.locator("#questions")).to_be_visible)
            truth_box = participant.locator("#again-answer")
            expect(truth_box).to_be_visible()
            expect(truth_box.locator('[data-truth="crepitus"] .truth')).to_have_text(
                str(case.truth["crepitus"])
            )
            screenshot(participant, "training_feel_again")
            expect(participant.locator("#answers-submit")).to_be_enabled()  # the truth, filled in
            participant.click("#answers-submit")
            expect(participant.locator("#feedback")).to_contain_text("Case 3: the answer")
            trials = _trials(server, session_id)
            listed = [(t["overall_index"], t["status"], t["reason"]) for t in trials[:5]]
            assert listed[2] == (3, "rated", AGAIN_REASON), listed
            again = participant.locator('#feedback [data-result="crepitus"] .verdict')
            expect(again).to_have_text("✓ right")
            expect(participant.locator("#feedback")).not_to_contain_text("✗ wrong")
            offset = 1
    soon(expect(participant.locator("#done")).to_be_visible)
    expect(participant.locator("#score")).to_contain_text("choice: ")
    screenshot(participant, "training_practice_done")

    # The answers export: one row per question of every case, the truth beside the answer.
    out = server.data_dir / "export"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "export",
            "--data",
            str(server.data_dir),
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    (answers_csv,) = out.glob("*_answers.csv")
    with answers_csv.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 10 * len(CREPITUS.spec.questions)
    crepitus = [r for r in rows if r["question"] == "crepitus"]
    assert [r["case"] for r in crepitus] == runtime_cases
    assert [r["correct"] for r in crepitus] == ["1" if n % 4 else "0" for n in range(1, 11)]
    assert {r["mode"] for r in rows} == {"practice"} and {r["participant"] for r in rows} == {
        "TR01"
    }


def _combination(server: LabServer, trial_id: str) -> int:
    """The trial's combination (its case), read from the server's own store."""
    with sqlite3.connect(server.data_dir / "crepitus.sqlite3") as db:
        (combination,) = db.execute(
            "SELECT combination FROM trials WHERE trial_id = ?", (trial_id,)
        ).fetchone()
    return int(combination)


def test_an_exam_reveals_no_truth_before_its_end(browser: Browser, server: LabServer) -> None:
    status, session = server.request(
        "POST",
        "/api/sessions",
        {"experiment": "training_crepitus", "participant": "TR02", "mode": "exam"},
        token=SECRET,
    )
    assert status == 201, session
    session_id = session["id"]
    status, pairing = server.request("POST", f"/api/sessions/{session_id}/pairing", token=SECRET)
    assert status == 201, pairing
    payloads: list[str] = []
    context = browser.new_context(viewport={"width": 820, "height": 1180}, has_touch=True)
    participant = context.new_page()

    def keep(response: Response) -> None:
        # Every API answer the page got (the static bundle names its own fields, e.g. truth).
        if response.url.startswith(f"{server.url}/api/"):
            try:
                payloads.append(response.text())
            except Exception:  # a redirect or an aborted request has no body
                payloads.append("")

    def frames(socket: WebSocket) -> None:
        socket.on("framereceived", lambda frame: payloads.append(str(frame)))

    participant.on("response", keep)
    participant.on("websocket", frames)
    participant.goto(f"{server.url}/participant")
    participant.fill("#code", pairing["code"])
    participant.click("#pair-button")
    expect(participant.locator("#waiting")).to_be_visible(timeout=15_000)
    token = participant.evaluate("localStorage.getItem('crepitus.participant_token')")
    right = 0
    for number in range(CREPITUS.trial_count):
        status, _ = server.request("POST", f"/api/sessions/{session_id}/trials/start", token=SECRET)
        assert status == 200
        soon(expect(participant.locator("#questions")).to_be_visible)
        case = CREPITUS.spec.cases[_combination(server, _current_trial_id(server, session_id))]
        said = "present" if number % 2 else "absent"
        right += said == case.truth["crepitus"]
        participant.click(f'[data-question="crepitus"] button[data-option="{said}"]')
        participant.click("#answers-submit")
        if number < CREPITUS.trial_count - 1:
            soon(expect(participant.locator("#waiting-text")).to_contain_text, "Saved ✓")
            expect(participant.locator("#feedback")).to_be_hidden()
            # Everything else the trainee's token reaches, asked directly.
            for path in (
                "/api/participant/state",
                "/api/whoami",
                "/api/sessions",
                f"/api/sessions/{session_id}",
                f"/api/sessions/{session_id}/audit",
            ):
                payloads.append(json.dumps(server.request("GET", path, token=token)))
            page = participant.content()
            assert "Truth:" not in page and 'class="truth"' not in page, page
            payloads.append(page)
    truths = {json.dumps(c.truth["where"])[1:-1] for c in CREPITUS.spec.cases if "where" in c.truth}
    for text in payloads:
        assert '"truth"' not in text and '"correct"' not in text, text[:300]
        assert not re.search(r'"(feedback|score)":\s*\[', text), text[:300]
        assert not any(t in text for t in truths), text[:300]
        assert "preset" not in text and "crepitus-flexion" not in text, text[:300]
    assert len(payloads) > 40
    # The end: the score per question type, exact.
    soon(expect(participant.locator("#done")).to_be_visible)
    expect(participant.locator('#score [data-score="choice"]')).to_have_text(
        f"choice: {right} of 10 ({round(right * 10)} %)"
    )
    screenshot(participant, "training_exam_score")
    context.close()
