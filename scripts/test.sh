#!/usr/bin/env bash
# The whole test suite: lint, types, then pytest (unit, serial-over-pty, API, real Chromium).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check .
.venv/bin/mypy
.venv/bin/python -m pytest "$@"
