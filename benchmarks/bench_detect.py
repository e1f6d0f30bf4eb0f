"""Benchmark of the detection front end: ``python benchmarks/bench_detect.py [--sizes WxH ...] [--json FILE]``.

Same as ``skysentry bench detect`` (implementation in ``skysentry.detect.bench``); results are
recorded in docs/performance.md, section "Issue 2 — detection front end".
"""

from __future__ import annotations

import sys

from skysentry.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "detect", *sys.argv[1:]]))
