"""JSON Lines events of ``skysentry watch --events FILE|-`` (docs/onboard.md §5).

One JSON object per line, each with ``event`` (``start``, ``detection``, ``track``, ``decision``,
``track_lost``, ``attitude``, ``stop``), ``frame`` and ``t`` (capture time [s]). Angles are in degrees,
pixel positions and sizes in pixels, rates in px/s, times in seconds; a value that does not exist
(no rate yet, no attitude) is ``null``, never NaN. A file is written under a temporary name and renamed
when the run ends (normally or by Ctrl-C); a run that fails with an error leaves no file. ``-`` writes
to stdout, line-buffered.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import IO, Any

from .._io import commit_file, json_ready
from ..errors import InputError

__all__ = ["AtomicStream", "EventWriter", "clean"]


#: JSON-ready copy of a value (NaN/inf → None, …): :func:`skysentry._io.json_ready`, every stage's
clean = json_ready


class AtomicStream:
    """A text file written under a temporary name beside ``path``, renamed on :meth:`close` and removed
    on :meth:`abort`; ``path="-"`` is stdout (never closed)."""

    def __init__(self, path: str | os.PathLike[str], *, option: str | None = None) -> None:
        self.path = str(path)
        self._tmp: Path | None = None
        if self.path == "-":
            self.fh: IO[str] = sys.stdout
            return
        target = Path(self.path)
        label = f"{option}: {target}" if option else str(target)
        if target.is_dir():
            raise InputError(f"{label}: is a folder, expected a file name")
        # the temporary file is made now, at start-up: an unwritable place fails before any work,
        # naming the user's path (never the temporary name)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(
                prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
            )
        except OSError as exc:
            raise InputError(f"{label}: cannot write ({exc.strerror or exc})") from None
        self._tmp = Path(tmp)
        self.fh = os.fdopen(fd, "w")

    def close(self) -> None:
        if self._tmp is None:
            with contextlib.suppress(Exception):
                self.fh.flush()
            return
        self.fh.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self._tmp, 0o666 & ~umask)
        commit_file(self._tmp, self.path)  # (inside commit_outputs: with the command's other outputs)
        self._tmp = None

    def abort(self) -> None:
        if self._tmp is None:
            return
        with contextlib.suppress(Exception):
            self.fh.close()
        with contextlib.suppress(FileNotFoundError):
            self._tmp.unlink()
        self._tmp = None


class EventWriter:
    """Write events as JSON Lines (module docstring); ``counts`` tallies them by type."""

    def __init__(self, path: str | os.PathLike[str], *, option: str | None = "--events") -> None:
        self._out = AtomicStream(path, option=option)
        self.counts: dict[str, int] = {}

    def write(self, event: str, **fields: Any) -> None:
        rec = {"event": event, **fields}
        self._out.fh.write(json.dumps(clean(rec), separators=(",", ":"), allow_nan=False) + "\n")
        if self._out.path == "-":
            self._out.fh.flush()
        self.counts[event] = self.counts.get(event, 0) + 1

    def close(self) -> None:
        self._out.close()

    def abort(self) -> None:
        self._out.abort()
