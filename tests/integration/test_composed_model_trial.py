"""Through the whole stack: a trial of a composed render model (crepitus in flexion mid-range +
lead-pipe rigidity, two presets composed in the experiment file) is planned by the study,
rendered by the controller on the simulated knee in virtual time, stored with its model and its
per-component torques, exported, and plotted in the analysis report; a preset-factor study
(the five spasticity grades) runs through the same path."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from backend.cli import main
from backend.clock import VirtualClock
from backend.control import Controller, ControlSettings
from backend.hardware.sim_device import SimulatedDevice
from backend.model import render
from backend.store.service import SessionService
from backend.study.presets import load_preset
from tests.store.helpers import EXPERIMENTS, StepClock

COMPOSED = """
name = "composed"
version = "1"
title = "Crepitus in flexion mid-range with lead-pipe rigidity"
[protocol]
sets = 1
method = "random"
trial_seconds = 6
[model]
preset = ["crepitus-flexion-mid-range", "rigidity-lead-pipe"]
[factors]
"rigidity.torque" = [0.4, 0.8]
"""

MAS = """
name = "mas"
version = "1"
title = "Spasticity grades"
[protocol]
sets = 2
method = "random"
trial_seconds = 2
[factors]
preset = ["spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
          "spasticity-mas3"]
"""


@pytest.fixture
def lab(tmp_path: Path) -> tuple[SessionService, Controller, Path]:
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    (experiments / "composed.toml").write_text(COMPOSED)
    (experiments / "mas.toml").write_text(MAS)
    (experiments / "crepitus_rating.toml").write_bytes(
        (EXPERIMENTS / "crepitus_rating.toml").read_bytes()
    )
    data = tmp_path / "data"
    store = SessionService(data / "crepitus.sqlite3", experiments, clock=StepClock())
    clock = VirtualClock()
    controller = Controller(SimulatedDevice(clock=clock), ControlSettings(), clock=clock)
    controller.start(thread=False)
    controller.run_for(0.05)
    yield store, controller, data
    controller.stop()
    store.close()


def run_trial(store: SessionService, controller: Controller, sid: str, seconds: float) -> str:
    """What the lab server does for one trial, with the loop stepped in virtual time."""
    trial = store.start_trial(sid, "experimenter")
    controller.start_trial(trial.render_model, trial.trial_id)
    controller.run_for(seconds)
    recording = controller.end_trial()
    controller.step()
    store.end_trial(sid, "experimenter", recording.columns, recording.quality)
    return trial.trial_id


def rate_paper_session(store: SessionService, participant: str, seed: int) -> None:
    """A full paper session (no telemetry), rated so that the report has an analysis."""
    sid = store.create_session("crepitus_rating", participant, "experimenter", seed=seed).session_id
    rng = np.random.default_rng(seed)
    for trial in store.get_session(sid).trials:
        store.start_trial(sid, "experimenter")
        store.end_trial(sid, "experimenter")
        assert trial.params is not None
        value = 1.0 + 2.0 * trial.params.max_static_torque - 2.0 * trial.params.kinetic_torque
        value = min(3.0, max(1.0, round((value + rng.normal(0, 0.2)) * 20) / 20))
        store.submit_rating(sid, trial.trial_id, value, f"{sid}-{trial.trial_id}", "participant")


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_composed_model_trial_runs_is_stored_exported_and_plotted(
    lab: tuple[SessionService, Controller, Path], tmp_path: Path
) -> None:
    store, controller, data = lab
    sid = store.create_session("composed", "P01", "experimenter", seed=11).session_id
    trial_id = run_trial(store, controller, sid, 6.0)
    store.submit_rating(sid, trial_id, 2.5, "r1", "participant")

    # stored with its model
    stored = next(t for t in store.get_session(sid).trials if t.trial_id == trial_id)
    assert stored.model is not None and stored.model.names == ("crepitus", "rigidity")
    assert stored.has_telemetry and not stored.trace_missing

    # the ratings export carries the model; the paper's columns stay, empty
    row = next(r for r in read_csv(store.export_session_csv(sid, tmp_path / "out"))
               if r["trial_id"] == trial_id)
    assert (row["T_k"], row["rating"], row["status"]) == ("", "2.5", "rated")
    exported = render.from_dict(json.loads(row["model"]))
    assert exported == stored.model
    crepitus, rigidity = exported.components
    assert crepitus.params == load_preset("crepitus-flexion-mid-range").components[0].params
    assert rigidity.params.torque in (0.4, 0.8)

    # the trace export has one torque column per component, summing to the torque
    trace = read_csv(store.export_trial_trace_csv(trial_id, tmp_path / "out"))
    assert len(trace) == 6000
    assert {"torque_crepitus", "torque_rigidity"} <= set(trace[0])
    phi = np.array([float(r["phi"]) for r in trace])
    phi_dot = np.array([float(r["phi_dot"]) for r in trace])
    parts = np.array([[float(r["torque_crepitus"]), float(r["torque_rigidity"])] for r in trace])
    torque = np.array([float(r["torque"]) for r in trace])
    np.testing.assert_allclose(parts.sum(axis=1), torque, rtol=0, atol=1e-12)
    in_flexion_window = (phi > 0.6) & (phi < 1.2) & (phi_dot > 0.1)
    assert np.any(in_flexion_window) and np.any(parts[in_flexion_window, 0] != 0.0)
    assert np.all(parts[(phi < 0.5) | (phi_dot < -0.06), 0] == 0.0)  # window, direction
    moving = np.abs(phi_dot) > 0.3
    assert np.median(np.abs(parts[moving, 1])) == pytest.approx(rigidity.params.torque, rel=0.05)

    # plotted in the report, with its component torques
    rate_paper_session(store, "P02", seed=1)
    rate_paper_session(store, "P03", seed=2)
    store.close()
    out = tmp_path / "report"
    assert main(["analyze", str(data), "--trial", trial_id, "--out", str(out)]) == 0
    html = (out / "report.html").read_text(encoding="utf-8")
    figure = next((out / "figures").glob(f"trace_*{trial_id}.png"))
    assert figure.stat().st_size > 10_000 and figure.stem in html
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert "not the paper's crepitus model" in json.dumps(summary)

    from analysis.traces import load_stored_traces

    (plotted,) = load_stored_traces(data, [trial_id])
    assert list(plotted.components) == ["crepitus", "rigidity"]
    np.testing.assert_allclose(plotted.components["rigidity"], parts[:, 1])


def test_a_preset_factor_study_presents_each_spasticity_grade_in_random_order(
    lab: tuple[SessionService, Controller, Path],
) -> None:
    store, controller, _ = lab
    sid = store.create_session("mas", "T01", "experimenter", seed=4).session_id
    shown: list[str] = []
    peaks: dict[str, float] = {}
    for _ in range(10):
        trial_id = run_trial(store, controller, sid, 2.0)
        trial = next(t for t in store.get_session(sid).trials if t.trial_id == trial_id)
        assert trial.model is not None and trial.model.name is not None
        shown.append(trial.model.name)
        columns = store.load_telemetry(trial_id)
        assert "torque_spasticity" in columns
        peaks[trial.model.name] = max(
            peaks.get(trial.model.name, 0.0), float(np.max(np.abs(columns["torque"])))
        )
        store.submit_rating(sid, trial_id, 2.0, f"k{trial_id}", "participant")
    grades = sorted(peaks)
    assert sorted(shown[:5]) == sorted(shown[5:]) == grades  # each set shows all five once
    assert shown[:5] != grades or shown[5:] != grades  # not in file order twice
    # the rendered resistance rises with the grade on the simulated knee
    ladder = [peaks[g] for g in ("spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus",
                                 "spasticity-mas2", "spasticity-mas3")]
    assert ladder == sorted(ladder) and ladder[-1] > ladder[0]
