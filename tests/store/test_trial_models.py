"""The store records each trial's whole render model: in the trials table, in the session's
snapshots (what the controller renders), in the ratings CSV (``preset`` and ``model`` columns,
the paper's columns unchanged) and in a trace CSV with one torque column per component."""

from __future__ import annotations

import csv
import json
import sqlite3
from pathlib import Path

import pytest

from backend.model import render
from backend.model.params import StickSlipParams
from backend.store.database import connect
from backend.store.migrations import MIGRATIONS, migrate, schema_version
from backend.store.rows import EXPORT_COLUMNS
from backend.store.service import SessionService
from backend.study.presets import load_preset
from tests.store.helpers import EXPERIMENTS, StepClock, make_columns, run_to_rating

HEAD = """
version = "1"
title = "Models"
[protocol]
sets = 2
method = "random"
trial_seconds = 10
"""

SPASTICITY = ("spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
              "spasticity-mas3")

FILES = {
    "composed": HEAD + """
[model]
preset = ["crepitus-flexion-mid-range", "rigidity-lead-pipe"]
[factors]
"rigidity.torque" = [0.3, 0.6]
""",
    "mas": HEAD + """
[factors]
preset = ["spasticity-mas0", "spasticity-mas1", "spasticity-mas1plus", "spasticity-mas2",
          "spasticity-mas3"]
""",
}


@pytest.fixture
def store(tmp_path: Path) -> SessionService:
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    for name, text in FILES.items():
        (experiments / f"{name}.toml").write_text(f'name = "{name}"\n' + text)
    (experiments / "crepitus_rating.toml").write_bytes(
        (EXPERIMENTS / "crepitus_rating.toml").read_bytes()
    )
    return SessionService(tmp_path / "data" / "crepitus.sqlite3", experiments, clock=StepClock())


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_each_trial_stores_and_renders_its_model(store: SessionService, tmp_path: Path) -> None:
    view = store.create_session("composed", "P01", "experimenter", seed=3)
    assert len(view.trials) == 4
    for trial in view.trials:
        assert trial.params is None and trial.model is not None
        assert trial.model.names == ("crepitus", "rigidity")
        assert trial.render_model is trial.model
    torques = sorted(t.model.components[1].params.torque for t in view.trials if t.model)
    assert torques == [0.3, 0.3, 0.6, 0.6]
    started = store.start_trial(view.session_id, "experimenter")
    stored = store.get_session(view.session_id).trials[0]
    assert started.model == stored.model  # restored from model_json
    store.close()
    with sqlite3.connect(store.db_path) as raw:
        documents = [json.loads(r[0]) for r in raw.execute("SELECT model_json FROM trials")]
        symbols = {r[0] for r in raw.execute("SELECT params_json FROM trials")}
    assert symbols == {"{}"}
    assert all(render.from_dict(d).names == ("crepitus", "rigidity") for d in documents)


def test_the_ratings_csv_gains_preset_and_model_and_keeps_the_paper_columns(
    store: SessionService, tmp_path: Path
) -> None:
    mas = store.create_session("mas", "P02", "experimenter", seed=5).session_id
    first = run_to_rating(store, mas)
    store.submit_rating(mas, first, 2.0, "k1", "participant")
    paper = store.create_session("crepitus_rating", "P02", "experimenter", seed=5).session_id
    rated = run_to_rating(store, paper)
    store.submit_rating(paper, rated, 2.5, "k2", "participant")
    mas_rows = _read(store.export_session_csv(mas, tmp_path / "out"))
    paper_rows = _read(store.export_session_csv(paper, tmp_path / "out"))
    assert tuple(mas_rows[0]) == tuple(paper_rows[0]) == EXPORT_COLUMNS
    assert EXPORT_COLUMNS[: EXPORT_COLUMNS.index("notes") + 1] == EXPORT_COLUMNS[:-2]
    assert EXPORT_COLUMNS[-2:] == ("preset", "model")
    assert len(mas_rows) == 10
    for set_number in ("1", "2"):
        presets = sorted(r["preset"] for r in mas_rows if r["set"] == set_number)
        assert presets == sorted(SPASTICITY)
    for row in mas_rows:
        assert row["T_k"] == row["T_smax"] == row["J"] == row["k_r"] == ""
        assert render.from_dict(json.loads(row["model"])) == load_preset(row["preset"])
    assert mas_rows[0]["rating"] == "2.0"
    row = paper_rows[0]
    assert row["preset"] == ""
    params = StickSlipParams.from_symbols({s: float(row[s]) for s in ("T_k", "T_smax", "J", "k_r")})
    assert render.from_dict(json.loads(row["model"])) == render.from_stick_slip(params)


def test_a_repeated_attempt_renders_the_same_model(store: SessionService) -> None:
    sid = store.create_session("mas", "P03", "experimenter", seed=1).session_id
    trial = store.start_trial(sid, "experimenter")
    store.interrupt_trial(sid, "e-stop", "system")
    attempts = [t for t in store.get_session(sid).trials if t.repeat_of == trial.trial_id]
    assert len(attempts) == 1
    again, first = attempts[0].model, trial.model
    assert again is not None and first is not None
    assert again == first and again.name == first.name


def test_the_trace_csv_has_one_torque_column_per_component(
    store: SessionService, tmp_path: Path
) -> None:
    sid = store.create_session("composed", "P04", "experimenter", seed=2).session_id
    trial_id = run_to_rating(store, sid)
    columns = make_columns(500)
    columns["torque_crepitus"] = 0.25 * columns["torque"]
    columns["torque_rigidity"] = 0.75 * columns["torque"]
    store.save_telemetry(trial_id, columns)
    path = store.export_trial_trace_csv(trial_id, tmp_path / "out")
    rows = _read(path)
    assert list(rows[0])[-2:] == ["torque_crepitus", "torque_rigidity"]
    for row in rows[:50]:
        total = float(row["torque_crepitus"]) + float(row["torque_rigidity"])
        assert total == pytest.approx(float(row["torque"]))


def test_trials_stored_before_models_read_as_the_crepitus_only_model(tmp_path: Path) -> None:
    """A database at the previous schema version: its trials have no model_json."""
    path = tmp_path / "data" / "crepitus.sqlite3"
    path.parent.mkdir()
    connection = connect(path)
    connection.execute("BEGIN")
    for statement in [s for migration in MIGRATIONS[:-1] for s in migration]:
        connection.execute(statement)
    connection.execute(f"PRAGMA user_version = {len(MIGRATIONS) - 1}")
    connection.execute("COMMIT")
    connection.close()
    old = SessionService(path, EXPERIMENTS, clock=StepClock())  # migrates
    sid = old.create_session("crepitus_rating", "P05", "experimenter", seed=4).session_id
    old.close()
    with sqlite3.connect(path) as raw:
        assert schema_version(raw) == len(MIGRATIONS)
        raw.execute("UPDATE trials SET model_json = NULL")  # as the old schema left them
    again = SessionService(path, EXPERIMENTS, clock=StepClock())
    trials = again.get_session(sid).trials
    assert all(t.params is not None for t in trials)
    for trial in trials:
        assert trial.params is not None
        assert trial.render_model == render.from_stick_slip(trial.params)
    rows = _read(again.export_session_csv(sid, tmp_path / "out"))
    assert json.loads(rows[0]["model"])["component"][0]["kind"] == "crepitus"
    again.close()


def test_the_model_migration_is_one_appended_column(tmp_path: Path) -> None:
    connection = connect(tmp_path / "db.sqlite3")
    migrate(connection)
    names = [row[1] for row in connection.execute("PRAGMA table_info(trials)")]
    assert names[-1] == "model_json"
    connection.close()


def test_a_session_read_builds_each_stored_model_once_and_as_stored(tmp_path: Path) -> None:
    # training_mixed has grinding cases, whose angle tables made a session read ~25 ms.
    service = SessionService(tmp_path / "lab.sqlite3", EXPERIMENTS, clock=StepClock())
    sid = service.create_session("training_mixed", "T01", "experimenter", seed=2).session_id
    first = service.get_session(sid).trials
    again = service.get_session(sid).trials
    service.close()
    with sqlite3.connect(tmp_path / "lab.sqlite3") as raw:
        stored = dict(raw.execute("SELECT trial_id, model_json FROM trials"))
    assert len(first) == len(stored) > 1
    for before, after in zip(first, again, strict=True):
        expected = render.from_dict(json.loads(stored[before.trial_id]))
        assert before.model == expected and before.model is not None
        assert before.model.name == expected.name
        assert after.model is before.model  # built once, then shared (models are immutable)
    distinct = {id(t.model) for t in first}
    assert len(distinct) == len(set(stored.values()))
