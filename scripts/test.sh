#!/usr/bin/env bash
# Every test of the project: Rust format/lint/unit tests, Python lint, the stub check, and pytest.
# This is the README's test command and exactly what CI runs (.ci/run).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source scripts/bootstrap.sh
echo "== cargo fmt"; cargo fmt --all --check
echo "== cargo clippy"; cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo test"; cargo test -p skysentry-core --quiet
echo "== ruff"; ruff check python tests benchmarks
echo "== stubtest"; python -m mypy.stubtest skysentry._core --allowlist scripts/stubtest-allowlist.txt
echo "== pytest"; python -m pytest "$@"
