#!/usr/bin/env bash
# Sets up everything the lab needs on a fresh machine: a virtual environment with the pinned
# Python packages, the frontend build, and (with --test) Debian's Chromium for browser tests.
set -euo pipefail
cd "$(dirname "$0")/.."
want_test=0
[ "${1:-}" = "--test" ] && want_test=1

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade "pip==25.3"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -e ".[dev]"

if [ -f frontend/package.json ]; then
    (cd frontend && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build)
fi

if [ "$want_test" = 1 ] && [ ! -x /usr/bin/chromium ]; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    else
        sudo apt-get update -qq
        sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    fi
fi
