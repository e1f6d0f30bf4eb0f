#!/usr/bin/env bash
# The README's main job: set up (first run only) and run `skysentry demo` on its built-in example.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source scripts/bootstrap.sh
skysentry demo --out "${1:-out/demo}"
