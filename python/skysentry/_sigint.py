"""Ctrl-C while the ``skysentry`` command line is still loading its modules (docs/errors.md).

Imported first by ``skysentry/__init__``: in the ``skysentry`` console script only, a SIGINT that
arrives before :func:`skysentry.cli.main` runs prints ``skysentry: error: interrupted`` and exits with
status 130 instead of a ``KeyboardInterrupt`` traceback from the middle of an import. Nothing has been
written at that point, so leaving at once loses nothing. :func:`skysentry.cli.main` restores Python's
own handler (its commands clean up their temporary files on ``KeyboardInterrupt``). Library users'
handlers are never touched. Importing this module installs the handler (console script only).
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["install", "is_cli_process", "restore"]


def is_cli_process() -> bool:
    """Whether this interpreter runs the ``skysentry`` console script."""
    name = os.path.basename(sys.argv[0] if sys.argv else "")
    return name in ("skysentry", "skysentry.exe", "skysentry-script.py")


def _quiet_interrupt(signum: int, frame: object) -> None:
    try:
        os.write(2, b"skysentry: error: interrupted\n")
    finally:
        os._exit(130)


def install() -> None:
    """Exit quietly with 130 on Ctrl-C until :func:`restore` (console script only)."""
    if is_cli_process() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _quiet_interrupt)


def restore() -> None:
    """Back to Python's ``KeyboardInterrupt`` (only if :func:`install` set the handler)."""
    if signal.getsignal(signal.SIGINT) is _quiet_interrupt:
        signal.signal(signal.SIGINT, signal.default_int_handler)


install()
