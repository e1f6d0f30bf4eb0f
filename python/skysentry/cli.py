"""The ``skysentry`` command line.

Each stage contributes its sub-commands from its own ``cli`` module (``skysentry.detect.cli`` and so
on) through a ``register(subparsers)`` function; handlers import their heavy dependencies lazily so
``skysentry --help`` stays fast.

One error path for every command (docs/errors.md): a bad argument (argparse) and a bad input found
while running both print exactly one line ``skysentry: error: ...`` on stderr and exit with status 2;
Ctrl-C (also while the modules are still loading) prints ``skysentry: error: interrupted`` and exits
with 130 (SIGTERM and SIGHUP clean up the same way and exit with 143 and 129); a closed stdout
(``skysentry thresholds | head -3``) ends the command quietly. OpenCV's and FFmpeg's own log lines are
silenced, so the one line is all the user sees.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from typing import Any, NoReturn

from . import _sigint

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

#: Environment set before OpenCV is first imported: no ``[ WARN:0…]`` lines, no FFmpeg messages
#: (``moov atom not found``); skysentry reports unreadable inputs itself, in one line.
QUIET_ENV = {"OPENCV_LOG_LEVEL": "SILENT", "OPENCV_FFMPEG_LOGLEVEL": "-8", "OPENCV_VIDEOIO_DEBUG": "0"}


class UsageError(SystemExit):
    """A command-line argument error (already printed as one line); :func:`main` returns 2 for it,
    anywhere else it exits with status 2 like argparse does."""

    def __init__(self) -> None:
        super().__init__(2)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with skysentry's error contract: one line ``skysentry: error: MESSAGE``, status 2.

    Used for the top-level parser and (argparse's default) every sub-parser under it."""

    def error(self, message: str) -> NoReturn:
        if message.startswith("the following arguments are required: COMMAND") or message.startswith(
            "the following arguments are required: BENCH"
        ):
            what = "COMMAND" if "COMMAND" in message else "BENCH"
            choices = _choices(self)
            message = f"a {what.lower()} is required ({', '.join(choices)}); see {self.prog} --help"
            unknown = [a for a in getattr(self, "_argv", ()) if a.startswith("-")]
            if unknown:
                message = f"unrecognized arguments: {' '.join(unknown)}; {message}"
        _print_error(message)
        raise UsageError()

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # an empty option value is never meant: `--out ''` used to write into the current folder,
        # `evaluate --out ''`, `detect --record ''` and `--aot ''` were silently ignored
        if action.option_strings and any(s == "" for s in arg_strings):
            self.error(f"argument {'/'.join(action.option_strings)}: must not be empty")
        return super()._get_values(action, arg_strings)


def _choices(parser: argparse.ArgumentParser) -> list[str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices)
    return []


def _one_line(text: str) -> str:
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return "; ".join(lines)


def _print_error(message: str) -> None:
    from ._io import public_message

    msg = _one_line(public_message(message))
    try:
        print(f"skysentry: error: {msg}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed too
        pass


def quiet_native_logs() -> None:
    """Silence OpenCV's and FFmpeg's log output (before cv2 is imported; also if it already is)."""
    for k, v in QUIET_ENV.items():
        os.environ.setdefault(k, v)
    cv2 = sys.modules.get("cv2")
    if cv2 is not None and hasattr(cv2, "setLogLevel"):
        try:
            cv2.setLogLevel(0)  # LOG_LEVEL_SILENT
        except Exception:  # pragma: no cover - very old OpenCV
            pass


def build_parser() -> argparse.ArgumentParser:
    import importlib
    import importlib.util

    from . import __version__

    parser = ArgumentParser(
        prog="skysentry",
        description="Vision-based detect-and-avoid: detect dim aircraft, decide collision, simulate avoidance.",
        epilog="Errors: one line 'skysentry: error: ...', exit status 2; interrupted: 130, terminated (SIGTERM/SIGHUP): 143/129 (docs/errors.md).",
    )
    parser.add_argument("--version", action="version", version=f"skysentry {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        if importlib.util.find_spec(name) is None:
            continue
        importlib.import_module(name).register(sub)
    return parser


def _stdout_closed() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP during a command: raised like Ctrl-C's ``KeyboardInterrupt`` (a subclass, so
    every clean-up that Ctrl-C runs — staged outputs removed, workers stopped — runs for it too), and
    :func:`main` exits with ``128 + signum`` (143, 129) as a process killed by it would."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def _termination_as_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` while a command runs (main thread only; the
    previous handlers come back afterwards, and a handler someone else installed is left alone)."""
    import signal
    import threading

    sigs = [getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]
    old: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in sigs:
            if signal.getsignal(sig) in (signal.SIG_DFL, None):
                old[sig] = signal.signal(sig, _terminate)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``skysentry ARGV``; returns the exit status (0 ok, 1 finished with errors listed, 2 bad input,
    130 interrupted); ``--help`` and ``--version`` exit through ``SystemExit(0)`` as argparse does."""
    from .errors import SkysentryError

    quiet_native_logs()
    try:
        _sigint.restore()
        parser = build_parser()
        parser._argv = list(sys.argv[1:] if argv is None else argv)  # type: ignore[attr-defined]
        args = parser.parse_args(argv)
        from ._parallel import ensure_pool

        ensure_pool()  # before any kernel: a command's frames run on this (main) thread
        with _termination_as_interrupt():
            rc = args.func(args)
        sys.stdout.flush()
    except UsageError:
        return 2
    except Terminated as exc:
        import signal

        _print_error(f"terminated ({signal.Signals(exc.signum).name})")
        return 128 + exc.signum
    except KeyboardInterrupt:
        _print_error("interrupted")
        return 130
    except BrokenPipeError as exc:
        if exc.filename is None:  # our stdout: the reader went away (`| head`); end quietly
            _stdout_closed()
            return 0
        _print_error(str(exc))
        return 2
    except (SkysentryError, OSError, ValueError, TypeError, OverflowError, MemoryError) as exc:
        if isinstance(exc, MemoryError):
            msg = "out of memory (reduce the sizes or counts given)"
        elif isinstance(exc, OSError) and not isinstance(exc, SkysentryError) and exc.filename is not None:
            msg = f"{exc.filename}: {exc.strerror or exc}"
        else:
            msg = str(exc) if str(exc) else type(exc).__name__
        _print_error(msg)
        return 2
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
