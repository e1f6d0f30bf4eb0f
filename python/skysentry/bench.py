"""``skysentry bench``: benchmarks (never tests), one sub-command per stage.

Sub-commands come from the modules in :data:`BENCH_MODULES`, each providing
``register_bench(subparsers)``; modules that do not exist (yet) are skipped, so a stage adds its
benchmark (e.g. ``skysentry bench campaign``) by adding its module name here.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util

__all__ = ["BENCH_MODULES", "register"]

#: Modules contributing ``skysentry bench`` sub-commands.
BENCH_MODULES = (
    "skysentry.detect.bench",
    "skysentry.evaluate.bench",
    "skysentry.sim.bench",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="run a benchmark (prints a table; speed is never asserted)")
    sub = p.add_subparsers(dest="bench_command", metavar="BENCH", required=True)
    for name in BENCH_MODULES:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:
            found = False
        if found:
            importlib.import_module(name).register_bench(sub)
