"""Benchmark: the full Table I campaign (3150 encounters) with 1 and 2 local workers.

Run: ``python benchmarks/bench_campaign.py [--variant paper] [--workers 1 2]``. Prints wall time,
encounters per second and the scaling efficiency (speed-up / workers). Also reachable as
``skysentry.sim.bench.run(args)`` for ``skysentry bench campaign``.
"""

from __future__ import annotations

import sys

from skysentry.sim.bench import main

if __name__ == "__main__":
    sys.exit(main())
