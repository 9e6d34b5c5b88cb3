"""Versioned schema migrations, tracked in ``PRAGMA user_version``.

Each migration is a tuple of statements applied in one transaction together with the version
bump, so a crash mid-migration leaves the previous version intact. Migrations are append-only:
never edit a released one, add the next.
"""

from __future__ import annotations

import sqlite3
from typing import Final

from backend.study.errors import StudyError

_V1: Final = (
    """CREATE TABLE sessions (
        session_id TEXT PRIMARY KEY,
        participant TEXT NOT NULL,
        experiment TEXT NOT NULL,
        experiment_version TEXT NOT NULL,
        design_json TEXT NOT NULL,
        seed INTEGER NOT NULL,
        state TEXT NOT NULL,
        paused_from TEXT,
        created_at TEXT NOT NULL,
        updated_at TEXT NOT NULL
    )""",
    """CREATE TABLE trials (
        trial_id TEXT PRIMARY KEY,
        session_id TEXT NOT NULL REFERENCES sessions(session_id),
        seq REAL NOT NULL,
        set_number INTEGER NOT NULL,
        combination INTEGER NOT NULL,
        params_json TEXT NOT NULL,
        status TEXT NOT NULL,
        repeat_of TEXT REFERENCES trials(trial_id),
        started_at TEXT,
        ended_at TEXT,
        reason TEXT,
        UNIQUE (session_id, seq)
    )""",
    "CREATE INDEX trials_by_session ON trials(session_id, seq)",
    """CREATE TABLE ratings (
        rating_id INTEGER PRIMARY KEY AUTOINCREMENT,
        session_id TEXT NOT NULL REFERENCES sessions(session_id),
        trial_id TEXT NOT NULL UNIQUE REFERENCES trials(trial_id),
        value REAL NOT NULL,
        idempotency_key TEXT NOT NULL UNIQUE,
        actor TEXT NOT NULL,
        recorded_at TEXT NOT NULL
    )""",
    """CREATE TABLE notes (
        note_id INTEGER PRIMARY KEY AUTOINCREMENT,
        session_id TEXT NOT NULL REFERENCES sessions(session_id),
        trial_id TEXT REFERENCES trials(trial_id),
        text TEXT NOT NULL,
        actor TEXT NOT NULL,
        at TEXT NOT NULL
    )""",
    """CREATE TABLE telemetry (
        trial_id TEXT PRIMARY KEY REFERENCES trials(trial_id),
        path TEXT NOT NULL,
        row_count INTEGER NOT NULL,
        saved_at TEXT NOT NULL
    )""",
    """CREATE TABLE audit (
        entry_id INTEGER PRIMARY KEY AUTOINCREMENT,
        session_id TEXT NOT NULL,
        at TEXT NOT NULL,
        actor TEXT NOT NULL,
        action TEXT NOT NULL,
        trial_id TEXT,
        before_json TEXT NOT NULL,
        after_json TEXT NOT NULL,
        detail TEXT
    )""",
    "CREATE INDEX audit_by_session ON audit(session_id, entry_id)",
    """CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit
       BEGIN SELECT RAISE(ABORT, 'the audit log is append-only: updates are refused'); END""",
    """CREATE TRIGGER audit_no_delete BEFORE DELETE ON audit
       BEGIN SELECT RAISE(ABORT, 'the audit log is append-only: deletes are refused'); END""",
    """CREATE TRIGGER ratings_no_delete BEFORE DELETE ON ratings
       BEGIN SELECT RAISE(ABORT, 'ratings are never deleted; void the trial instead'); END""",
)

#: Link quality per trial (issue 9, item 11): one row per trial that the controller measured.
_TRIAL_QUALITY: Final = (
    """CREATE TABLE trial_quality (
        trial_id TEXT PRIMARY KEY REFERENCES trials(trial_id),
        ticks INTEGER NOT NULL CHECK (ticks >= 0),
        new_sample_fraction REAL NOT NULL CHECK (new_sample_fraction BETWEEN 0 AND 1),
        longest_gap_ms REAL NOT NULL CHECK (longest_gap_ms >= 0),
        bad_frames INTEGER NOT NULL CHECK (bad_frames >= 0),
        crc_errors INTEGER NOT NULL CHECK (crc_errors >= 0),
        saturated_ticks INTEGER NOT NULL CHECK (saturated_ticks >= 0),
        degraded INTEGER NOT NULL CHECK (degraded IN (0, 1))
    )""",
)


#: Participant and observer tokens (hashed), so that paired tablets survive a restart.
_V_TOKENS: Final = (
    """CREATE TABLE tokens (
        token_id TEXT PRIMARY KEY,
        token_hash TEXT NOT NULL UNIQUE,
        role TEXT NOT NULL CHECK (role IN ('participant', 'observer')),
        session_id TEXT,
        created_at REAL NOT NULL,
        expires_at REAL NOT NULL,
        last_seen_at REAL,
        revoked_at REAL
    )""",
    "CREATE INDEX tokens_by_session ON tokens(session_id)",
)

#: The render model of each trial (issue 12): ``RenderModel.as_dict()`` as JSON. NULL for a
#: trial stored before models were recorded: it rendered the crepitus-only model of params_json.
_TRIAL_MODEL: Final = ("ALTER TABLE trials ADD COLUMN model_json TEXT",)

#: The chooser state of adaptive sessions (issue 14, item 4): one row per adaptive session,
#: rewritten in the transaction of every answer (``state_json``: the chooser's ``to_dict()``).
#: ``stop_reason`` is set once the design's stopping rule has ended the session.
_ADAPTIVE_STATE: Final = (
    """CREATE TABLE adaptive_state (
        session_id TEXT PRIMARY KEY REFERENCES sessions(session_id),
        kind TEXT NOT NULL CHECK (kind IN ('optimize', 'threshold')),
        answers INTEGER NOT NULL CHECK (answers >= 0),
        state_json TEXT NOT NULL,
        stop_reason TEXT,
        updated_at TEXT NOT NULL
    )""",
)

#: Training mode (issue 13): one row per (trial, question) answered; ``value_json`` is the
#: checked answer (JSON null for an optional question left blank), all rows of one submission
#: share its idempotency key; ``answer_seconds`` is the time from the trial's end to the commit.
_V_ANSWERS: Final = (
    """CREATE TABLE answers (
        answer_id INTEGER PRIMARY KEY AUTOINCREMENT,
        session_id TEXT NOT NULL REFERENCES sessions(session_id),
        trial_id TEXT NOT NULL REFERENCES trials(trial_id),
        question_id TEXT NOT NULL,
        value_json TEXT NOT NULL,
        idempotency_key TEXT NOT NULL,
        actor TEXT NOT NULL,
        recorded_at TEXT NOT NULL,
        answer_seconds REAL CHECK (answer_seconds IS NULL OR answer_seconds >= 0),
        UNIQUE (trial_id, question_id)
    )""",
    "CREATE INDEX answers_by_key ON answers(idempotency_key)",
    "CREATE INDEX answers_by_session ON answers(session_id, answer_id)",
    """CREATE TRIGGER answers_no_delete BEFORE DELETE ON answers
       BEGIN SELECT RAISE(ABORT, 'answers are never deleted; void the trial instead'); END""",
    """CREATE TRIGGER answers_no_update BEFORE UPDATE ON answers
       BEGIN SELECT RAISE(ABORT, 'answers are never changed; void the trial instead'); END""",
)

#: The two stimuli of a two-interval (threshold) trial (issue 14, item 3): both full models (paper
#: symbols), which interval held the comparison, Δ = comparison − reference, and the segment
#: lengths [s] (interval, pause, interval from the trace's first row). A repeated trial (after
#: an interruption) has no row of its own: it presents its ``repeat_of``'s. Never changed.
_TRIAL_INTERVALS = (
    """CREATE TABLE trial_intervals (
        trial_id TEXT PRIMARY KEY REFERENCES trials(trial_id),
        session_id TEXT NOT NULL REFERENCES sessions(session_id),
        first_json TEXT NOT NULL,
        second_json TEXT NOT NULL,
        comparison_first INTEGER NOT NULL CHECK (comparison_first IN (0, 1)),
        difference REAL NOT NULL,
        interval_seconds REAL NOT NULL CHECK (interval_seconds > 0),
        pause_seconds REAL NOT NULL CHECK (pause_seconds >= 0)
    )""",
    "CREATE INDEX trial_intervals_by_session ON trial_intervals(session_id)",
    """CREATE TRIGGER trial_intervals_no_update BEFORE UPDATE ON trial_intervals
       BEGIN SELECT RAISE(ABORT, 'a trial''s stimuli are never changed'); END""",
    """CREATE TRIGGER trial_intervals_no_delete BEFORE DELETE ON trial_intervals
       BEGIN SELECT RAISE(ABORT, 'a trial''s stimuli are never deleted'); END""",
)

#: Migration ``i`` takes the schema from version ``i`` to ``i + 1``.
MIGRATIONS: Final[tuple[tuple[str, ...], ...]] = (
    _V1,
    _TRIAL_QUALITY,
    _V_TOKENS,
    _TRIAL_MODEL,
    _ADAPTIVE_STATE,
    _V_ANSWERS,
    _TRIAL_INTERVALS,
)
SCHEMA_VERSION: Final = len(MIGRATIONS)


def schema_version(connection: sqlite3.Connection) -> int:
    version: int = connection.execute("PRAGMA user_version").fetchone()[0]
    return version


def migrate(connection: sqlite3.Connection) -> int:
    """Bring the database to :data:`SCHEMA_VERSION`; returns the number of migrations applied.

    The connection must be in autocommit mode (``isolation_level=None``).

    Raises:
        StudyError: the database was written by newer software.
    """
    applied = 0
    while True:
        connection.execute("BEGIN IMMEDIATE")
        try:
            version = schema_version(connection)
            if version > SCHEMA_VERSION:
                raise StudyError(
                    f"the database schema is version {version}, newer than this software "
                    f"(which knows versions up to {SCHEMA_VERSION}); upgrade crepitus-lab"
                )
            if version == SCHEMA_VERSION:
                connection.execute("COMMIT")
                return applied
            for statement in MIGRATIONS[version]:
                connection.execute(statement)
            connection.execute(f"PRAGMA user_version = {version + 1}")
            connection.execute("COMMIT")
            applied += 1
        except BaseException:
            connection.execute("ROLLBACK")
            raise
