#!/usr/bin/env bash
# Re-make the shipped real-video thresholds, python/skysentry/detect/data/thresholds_real.json, with
# `skysentry calibrate` on the dev and real data sets at R = 1 false-alarm event per hour of video, with
# 5-fold cross-validation by sequence (seed 0) recorded in the file. Run it whenever the detector's
# real-video configuration changes (the file is refused by `--thresholds` once it no longer matches):
#
#     bash scripts/calibrate_defaults.sh [extra calibrate options, e.g. the profile's --se/--p-stay ...]
#
# Environment: SKYSENTRY_DATA (default ../shared/data: DATA/dev and DATA/real), FAR (default 1).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
DATA="${SKYSENTRY_DATA:-../shared/data}"
exec python -m skysentry.cli calibrate "$DATA/dev" "$DATA/real" --far "${FAR:-1}" --folds 5 --seed 0 \
    --out python/skysentry/detect/data/thresholds_real.json "$@"
