#!/usr/bin/env bash
# Sets up everything the lab needs on a fresh machine: a virtual environment with the pinned
# Python packages, the frontend build, the firmware's host library, and (with --test) Debian's
# Chromium for browser tests and the ARM cross compiler and QEMU for the firmware tests.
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

apt_install() {
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
    else
        sudo apt-get update -qq
        sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
    fi
}

if [ "$want_test" = 1 ] && [ ! -x /usr/bin/chromium ]; then
    apt_install chromium
fi

# The reference firmware (firmware/): the lab needs only gcc, for the host library that the
# simulated dummy and the emulator run. The tests (and `make firmware`) also need Debian's
# Cortex-M cross compiler with newlib-nano, and QEMU to boot the STM32F405 build.
missing=()
command -v gcc >/dev/null || missing+=(gcc)
if [ "$want_test" = 1 ]; then
    command -v arm-none-eabi-gcc >/dev/null || missing+=(gcc-arm-none-eabi)
    [ -d /usr/lib/arm-none-eabi/newlib ] || missing+=(libnewlib-arm-none-eabi)
    command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
fi
if [ "${#missing[@]}" -gt 0 ]; then
    apt_install "${missing[@]}"
fi
make -s -C firmware host

# The compiled control path (backend/compiled.py): the 1 kHz loop's modules built by mypyc
# (the pinned mypy) into build/compiled/. Where the build fails or a source has changed since,
# the lab runs the sources, which give the same traces to the bit.
.venv/bin/python scripts/build_compiled.py \
    || echo "setup: the compiled control path was not built; the lab runs its sources" >&2
