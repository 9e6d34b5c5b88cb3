"""``crepitus export``: write ratings CSVs (and optionally trial traces) from the data folder."""

from __future__ import annotations

import argparse
import sqlite3
from pathlib import Path

from backend.cli import CliError
from backend.store.public import DB_FILENAME, database_path, default_data_dir
from backend.store.service import SessionService
from backend.study.errors import StudyError

NAME = "export"
HELP = (
    "Export sessions as long-format ratings CSV (one row per trial) and, for training "
    "sessions, answers CSV (one row per answer), optionally with traces."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        help=f"data folder holding {DB_FILENAME} (default: {default_data_dir()})",
    )
    parser.add_argument("--session", default=None, help="export only this session id")
    parser.add_argument(
        "--out", type=Path, default=Path("."), help="output folder (default: current folder)"
    )
    parser.add_argument(
        "--traces", action="store_true", help="also write each stored trial trace as CSV"
    )


def run(args: argparse.Namespace) -> int:
    data: Path = args.data if args.data is not None else default_data_dir()
    database = database_path(data)
    if not database.is_file():
        raise CliError(f"no database at {database} (give the data folder with --data)")
    try:
        # Export uses each session's stored design; the experiments folder is not read. No
        # recovery: a server may be running a trial on this database right now.
        service = SessionService(database, data / "experiments", recover=False)
    except (StudyError, sqlite3.Error, OSError) as error:
        raise CliError(f"cannot open {database}: {error}") from None
    try:
        sessions = service.list_sessions()
        if args.session is not None:
            sessions = [s for s in sessions if s.session_id == args.session]
            if not sessions:
                raise CliError(f"no session {args.session!r} in {database}")
        if not sessions:
            raise CliError(f"{database} holds no sessions")
        written = 0
        for session in sessions:
            print(service.export_session_csv(session.session_id, args.out))
            written += 1
            answered = service.export_session_answers_csv(session.session_id, args.out)
            if answered is not None:  # training mode: the answers CSV (docs/analysis.md)
                print(answered)
                written += 1
            intervals = service.export_session_intervals_csv(session.session_id, args.out)
            if intervals is not None:  # threshold sessions: both stimuli (docs/adaptive.md)
                print(intervals)
                written += 1
            if args.traces:
                for trial in session.trials:
                    if trial.has_telemetry:
                        print(service.export_trial_trace_csv(trial.trial_id, args.out))
                        written += 1
    except OSError as error:
        raise CliError(f"cannot write to {args.out}: {error}") from None
    finally:
        service.close()
    return 0 if written else 1
