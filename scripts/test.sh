#!/usr/bin/env bash
# The whole test suite: lint, types, the frontend's unit tests, then pytest (unit, property,
# serial over a real pty, API and schemathesis, and end to end in real Chromium).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check .
.venv/bin/mypy
(cd frontend && npm test --silent)
.venv/bin/python -m pytest --durations=20 "$@"
