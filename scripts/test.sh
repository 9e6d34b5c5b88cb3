#!/usr/bin/env bash
# The whole test suite: lint, types, the frontend's unit tests (vitest), then pytest (unit,
# property, serial over a real pty, API and schemathesis, and end to end in real Chromium).
#
# pytest runs in two phases (tests/conftest.py): first every test whose subject is not real
# time, spread over PYTEST_WORKERS pytest-xdist workers (default 2, the cores of the lab's CI
# machine); then the tests marked realtime or e2e, one at a time, so that no other test starves
# their clocks. Each test is in exactly one phase; a phase that selects nothing fails (exit 5).
# The serial phase runs even when the parallel one failed; the script then exits 1.
# Arguments go to both phases (e.g. -x, or -k NAME).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check .
.venv/bin/mypy
(cd frontend && npm test --silent)
parallel=0
serial=0
.venv/bin/python -m pytest --phase parallel -n "${PYTEST_WORKERS:-2}" --durations=20 "$@" \
    || parallel=$?
.venv/bin/python -m pytest --phase serial --durations=20 "$@" || serial=$?
if [ "$parallel" != 0 ] || [ "$serial" != 0 ]; then
    echo "test.sh: the parallel phase exited $parallel, the serial phase $serial" >&2
    exit 1
fi
