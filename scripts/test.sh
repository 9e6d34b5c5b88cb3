#!/usr/bin/env bash
# The whole test suite: lint, types, the frontend's unit tests (vitest), then pytest (unit,
# property, serial over a real pty, API and schemathesis, and end to end in real Chromium).
#
# pytest runs once, serially (the default). PYTEST_WORKERS=N (N > 0) runs it in two phases
# instead (tests/conftest.py): first every test whose subject is not real time, spread over N
# pytest-xdist workers; then the tests marked realtime or e2e, one at a time. Each test is in
# exactly one phase; a phase that selects nothing fails (exit 5); the serial phase runs even
# when the parallel one failed, and the script then exits 1. Not the default: on the shared
# 2-core machine two workers saved no time under the other engineers' load and starved the
# in-process 1 kHz loop of some API tests (a watchdog fault, a short trace).
# Arguments go to pytest (to both phases), e.g. -x or -k NAME.
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check .
.venv/bin/mypy
(cd frontend && npm test --silent)
if [ "${PYTEST_WORKERS:-0}" = 0 ]; then
    exec .venv/bin/python -m pytest --durations=20 "$@"
fi
parallel=0
serial=0
.venv/bin/python -m pytest --phase parallel -n "$PYTEST_WORKERS" --durations=20 "$@" \
    || parallel=$?
.venv/bin/python -m pytest --phase serial --durations=20 "$@" || serial=$?
if [ "$parallel" != 0 ] || [ "$serial" != 0 ]; then
    echo "test.sh: the parallel phase exited $parallel, the serial phase $serial" >&2
    exit 1
fi
