#!/usr/bin/env bash
# Create the project's virtual environment (.venv) and install skysentry into it (editable, with the
# Rust extension built by maturin in release mode). Sourced by scripts/demo.sh and scripts/test.sh;
# safe to run again: it only reinstalls.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
fi
# Headless Chromium for the HTML-report test (Debian package), installed once if missing.
if [ "${SKYSENTRY_NO_APT:-0}" != "1" ] && ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
        || echo "bootstrap: could not install chromium; the report browser test will fail" >&2
fi
.venv/bin/python -m pip install --quiet -e ".[dev]"
export PATH="$ROOT/.venv/bin:$PATH"
export VIRTUAL_ENV="$ROOT/.venv"
