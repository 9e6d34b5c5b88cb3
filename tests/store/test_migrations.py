import sqlite3
from pathlib import Path

import pytest

from backend.store.database import connect
from backend.store.migrations import SCHEMA_VERSION, migrate, schema_version
from backend.study.errors import StudyError

TABLES = {"sessions", "trials", "ratings", "notes", "telemetry", "audit"}


def test_migration_from_an_empty_database(tmp_path: Path) -> None:
    connection = connect(tmp_path / "new.sqlite3")
    assert schema_version(connection) == 0
    assert migrate(connection) == SCHEMA_VERSION
    assert schema_version(connection) == SCHEMA_VERSION
    names = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
    assert names >= TABLES
    assert migrate(connection) == 0  # idempotent
    connection.close()


def test_durable_pragmas(tmp_path: Path) -> None:
    connection = connect(tmp_path / "db.sqlite3")
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert connection.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    assert connection.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    connection.close()


def test_newer_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "db.sqlite3"
    with sqlite3.connect(path) as raw:
        raw.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    connection = connect(path)
    with pytest.raises(StudyError, match="newer than this software"):
        migrate(connection)
    connection.close()


def test_audit_log_cannot_be_edited_or_deleted(tmp_path: Path) -> None:
    connection = connect(tmp_path / "db.sqlite3")
    migrate(connection)
    connection.execute(
        "INSERT INTO audit (session_id, at, actor, action, before_json, after_json)"
        " VALUES ('s', 't', 'system', 'x', '{}', '{}')"
    )
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        connection.execute("UPDATE audit SET action = 'y'")
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        connection.execute("DELETE FROM audit")
    assert [tuple(r) for r in connection.execute("SELECT action FROM audit")] == [("x",)]
    connection.close()


def test_rating_keys_and_trials_are_unique(tmp_path: Path) -> None:
    connection = connect(tmp_path / "db.sqlite3")
    migrate(connection)
    connection.execute(
        "INSERT INTO sessions VALUES ('s', 'P', 'e', '1', '{}', 1, 'ready', NULL, 't', 't')"
    )
    for trial in ("t1", "t2"):
        connection.execute(
            "INSERT INTO trials (trial_id, session_id, seq, set_number, combination,"
            " params_json, status) VALUES (?, 's', ?, 1, 0, '{}', 'pending')",
            (trial, 1.0 if trial == "t1" else 2.0),
        )
    insert = (
        "INSERT INTO ratings (session_id, trial_id, value, idempotency_key, actor, recorded_at)"
        " VALUES ('s', ?, 2.0, ?, 'participant', 't')"
    )
    connection.execute(insert, ("t1", "k1"))
    with pytest.raises(sqlite3.IntegrityError):
        connection.execute(insert, ("t1", "k2"))
    with pytest.raises(sqlite3.IntegrityError):
        connection.execute(insert, ("t2", "k1"))
    with pytest.raises(sqlite3.IntegrityError, match="never deleted"):
        connection.execute("DELETE FROM ratings")
    connection.close()
