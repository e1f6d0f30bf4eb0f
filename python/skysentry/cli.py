"""The ``skysentry`` command line.

Each stage contributes its sub-commands from its own ``cli`` module (``skysentry.detect.cli`` and so
on) through a ``register(subparsers)`` function; handlers import their heavy dependencies lazily so
``skysentry --help`` stays fast. Errors print one line ``skysentry: error: ...`` and exit with 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from . import __version__
from .errors import SkysentryError

#: Modules that contribute sub-commands, in the order of the pipeline.
COMMAND_MODULES = (
    "skysentry.detect.cli",
    "skysentry.decide.cli",
    "skysentry.sim.cli",
    "skysentry.scenes.cli",
    "skysentry.evaluate.cli",
    "skysentry.report.cli",
    "skysentry.demo",
    "skysentry.bench",
    "skysentry.onboard.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skysentry",
        description="Vision-based detect-and-avoid: detect dim aircraft, decide collision, simulate avoidance.",
    )
    parser.add_argument("--version", action="version", version=f"skysentry {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        if importlib.util.find_spec(name) is None:
            continue
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except (SkysentryError, OSError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"skysentry: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("skysentry: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
