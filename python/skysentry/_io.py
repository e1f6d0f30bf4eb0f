"""Small I/O helpers shared by every stage: atomic outputs, committed together, and a progress bar.

* :func:`atomic_path` / :func:`atomic_open`: one output file, written under a hidden temporary name
  beside it and renamed onto it only when the block succeeds.
* :func:`atomic_dir`: one output folder, written under a hidden temporary name and renamed at the end.
* :func:`read_json`: a JSON input file parsed with every way it can fail as ``OSError`` or
  ``ValueError`` (so a caller's one ``except`` names the file for each of them).
* :func:`commit_file`: a writer's own finished temporary file onto its target, deferred like the
  others inside an output set.
* :class:`OutputSet` (``with commit_outputs():``): every output of one command together. Inside it,
  the renames of :func:`atomic_path` and :func:`atomic_dir` are deferred until the block ends without an
  error, so a command's outputs appear together or not at all (docs/errors.md). Writes into a folder
  that is itself being staged (by :func:`atomic_dir`) are renamed at once, so they can be read back.

Errors name the user's path, never the hidden temporary one (:func:`public_message` maps any temporary
name back to its target).
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any, TypeVar

from .errors import InputError

__all__ = [
    "OutputSet",
    "atomic_dir",
    "atomic_open",
    "atomic_path",
    "check_regular_file",
    "commit_file",
    "commit_outputs",
    "csv_ready",
    "discard_new_dir_on_error",
    "json_ready",
    "progress",
    "public_message",
    "read_json",
]

T = TypeVar("T")

_CURRENT: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar("skysentry_outputs", default=None)
#: temporary name → the user's path (most recent last; bounded)
_TEMP_NAMES: dict[str, str] = {}
#: temporary folders being written (writes inside them are renamed at once)
_STAGING_DIRS: set[str] = set()


def json_ready(v: Any) -> Any:
    """JSON-ready copy of ``v`` for a strict writer (``allow_nan=False``): NaN/inf → None (``null``:
    JSON has no NaN, and Python's bare ``NaN`` token is invalid JSON for every other reader), tuples →
    lists, numpy scalars and arrays → Python, dict keys → strings."""
    if isinstance(v, dict):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_ready(x) for x in v]
    if hasattr(v, "tolist") and not isinstance(v, str | bytes):
        return json_ready(v.tolist())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def csv_ready(row: Mapping[str, Any]) -> dict[str, Any]:
    """A CSV row with every NaN (a quantity not defined here: a standard error of one value, a rate
    without targets) as an empty cell, the way the per-sequence tables leave a missing range blank;
    infinities stay (they are values: the threshold at the end of an operating curve)."""
    return {k: "" if _is_nan(v) else v for k, v in row.items()}


def _is_nan(v: Any) -> bool:
    """NaN as a Python float or a numpy floating scalar (without importing numpy here)."""
    if isinstance(v, float) or getattr(getattr(v, "dtype", None), "kind", "") == "f":
        return math.isnan(float(v))
    return False


def check_regular_file(path: str | os.PathLike[str]) -> None:
    """``OSError`` unless ``path`` is missing (the caller's open says so) or a regular file: reading a
    FIFO, a socket or a device as an input would block until someone writes to it — a hang, not an
    error (``/dev/null`` and friends are refused the same way)."""
    p = Path(path)
    if p.exists() and not p.is_file():
        raise OSError("a folder, not a file" if p.is_dir() else "not a regular file (a FIFO, socket or device)")


def read_json(path: str | os.PathLike[str]) -> Any:
    """The JSON document in the file ``path`` (UTF-8).

    Every failure is one of two kinds, each with a one-line message for the caller to put after the
    file's name: ``OSError`` (``FileNotFoundError`` when it does not exist) or ``ValueError`` — bad
    syntax (``json.JSONDecodeError``), undecodable bytes (``UnicodeDecodeError``), an integer longer
    than Python converts (``int_max_str_digits``), or arrays/objects nested too deeply for the parser
    (``RecursionError`` in ``json``, raised here as ``ValueError``).
    """
    p = Path(path)
    check_regular_file(p)
    text = p.read_text(encoding="utf-8-sig")  # (a byte-order mark, as some editors write, is not JSON)
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError("arrays or objects nested too deeply") from None


def _remember(tmp: Path, target: Path) -> None:
    _TEMP_NAMES[str(tmp)] = str(target)
    _TEMP_NAMES[os.path.abspath(tmp)] = str(target)
    while len(_TEMP_NAMES) > 512:
        _TEMP_NAMES.pop(next(iter(_TEMP_NAMES)))


def public_message(text: str) -> str:
    """``text`` with every hidden temporary name replaced by the path the user gave."""
    for tmp, target in sorted(_TEMP_NAMES.items(), key=lambda kv: -len(kv[0])):
        if tmp in text:
            text = text.replace(tmp, target)
    return text


def _umask_mode(base: int) -> int:
    umask = os.umask(0)
    os.umask(umask)
    return base & ~umask


def _inside_staging_dir(target: Path) -> bool:
    p = os.path.abspath(target)
    return any(p.startswith(d + os.sep) for d in _STAGING_DIRS)


def _make_parent(target: Path, label: str) -> list[Path]:
    """Create the missing parents of ``target``; return those created (outermost first)."""
    missing = []
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        missing.append(parent)
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{label}: cannot write: {parent} is not a folder")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{label}: cannot write ({exc.strerror or exc})") from None
    return list(reversed(missing))


def _remove_empty(dirs: Iterable[Path]) -> None:
    for d in sorted(dirs, key=lambda p: -len(str(p))):
        with contextlib.suppress(OSError):
            d.rmdir()


class OutputSet:
    """The outputs of one command, committed together (use :func:`commit_outputs`).

    While the set is active (``with OutputSet():``), :func:`atomic_path` and :func:`atomic_dir` stage
    their results under hidden temporary names; leaving the block normally renames every one of them
    onto its target, leaving it by an exception (including ``KeyboardInterrupt``) removes them all,
    together with the folders created for them.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []
        self._dirs: list[tuple[Path, Path]] = []
        self._created: list[Path] = []
        self._token: contextvars.Token[OutputSet | None] | None = None
        self._parent: OutputSet | None = None

    def __enter__(self) -> OutputSet:
        self._parent = _CURRENT.get()  # a nested set joins the enclosing one
        self._token = _CURRENT.set(self)
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        assert self._token is not None
        _CURRENT.reset(self._token)
        if exc_type is not None:
            self.discard()
        elif self._parent is not None:
            self._parent._files += self._files
            self._parent._dirs += self._dirs
            self._parent._created += self._created
            self._files, self._dirs, self._created = [], [], []
        else:
            self.commit()

    def _stage_file(self, tmp: Path, target: Path) -> None:
        self._files.append((tmp, target))

    def _stage_dir(self, tmp: Path, target: Path) -> None:
        self._dirs.append((tmp, target))

    def commit(self) -> None:
        """Rename every staged output onto its target."""
        for tmp, target in self._dirs:
            _commit_dir(tmp, target)
        for tmp, target in self._files:
            os.replace(tmp, target)
        self._files, self._dirs, self._created = [], [], []

    def discard(self) -> None:
        """Remove every staged output (and the folders created for them)."""
        for tmp, _ in self._files:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        for tmp, _ in self._dirs:
            _STAGING_DIRS.discard(os.path.abspath(tmp))
            shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(self._created)
        self._files, self._dirs, self._created = [], [], []


def commit_file(tmp: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Put the finished temporary file ``tmp`` onto ``target``: at once, or — inside
    :func:`commit_outputs` — together with the set's other outputs when the set ends (for writers that
    keep their own temporary file open for a whole run, e.g. ``watch``'s event log)."""
    tmp_path, target_path = Path(tmp), Path(target)
    outs = _CURRENT.get()
    if outs is not None and not _inside_staging_dir(target_path):
        outs._stage_file(tmp_path, target_path)
    else:
        os.replace(tmp_path, target_path)


def commit_outputs() -> OutputSet:
    """``with commit_outputs():`` — the outputs written in the block appear together or not at all."""
    return OutputSet()


def _commit_dir(tmp: Path, target: Path) -> None:
    _STAGING_DIRS.discard(os.path.abspath(tmp))
    os.chmod(tmp, _umask_mode(0o777))
    if not target.exists():
        os.replace(tmp, target)
        return
    # an existing folder (a re-run): replace its entries by the new ones, then drop the staging folder
    for entry in sorted(tmp.iterdir()):
        dest = target / entry.name
        if dest.is_dir() and not dest.is_symlink():
            shutil.rmtree(dest)
        os.replace(entry, dest)
    tmp.rmdir()


def _check_target(target: Path, label: str) -> None:
    if target.is_dir():
        raise InputError(f"{label}: is a folder, expected a file name")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, what: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    A failure (exception) removes the temporary file, so no half-written output is ever left. The
    temporary name keeps the suffix of ``path`` so that writers that choose a format by suffix
    (matplotlib, OpenCV) still work. Inside an :class:`OutputSet` the rename waits for the whole set.
    ``what`` (e.g. ``"--stats"``) prefixes error messages; by default they name ``path``.
    """
    target = Path(path)
    label = f"{what}: {target}" if what else str(target)
    _check_target(target, label)
    outs = _CURRENT.get()
    deferred = outs is not None and not _inside_staging_dir(target)
    created = _make_parent(target, label)
    if deferred:
        assert outs is not None
        outs._created.extend(created)
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
        )
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"{label}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    _remember(tmp_path, target)
    try:
        yield tmp_path
        # mkstemp creates the file 0600; give the result the usual umask-derived mode.
        os.chmod(tmp_path, _umask_mode(0o666))
        if deferred:
            assert outs is not None
            outs._stage_file(tmp_path, target)
        else:
            os.replace(tmp_path, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if not deferred:
            _remove_empty(created)
        # a write that failed (disk full, …): name the user's path, not the temporary one
        if isinstance(exc, OSError) and not isinstance(exc, InputError):
            if exc.filename is None or str(exc.filename) in (str(tmp_path), str(target)):
                raise InputError(f"{label}: cannot write ({exc.strerror or exc})") from None
        raise


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str], mode: str = "w", *, what: str | None = None, **kwargs: Any
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` and rename it onto ``path`` when the block succeeds."""
    with atomic_path(path, what=what) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str], *, what: str | None = None) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; it becomes ``path`` when the block succeeds.

    An existing folder ``path`` keeps the entries the new one does not replace. A failure removes the
    temporary folder. Inside an :class:`OutputSet` the rename waits for the whole set.
    """
    target = Path(path)
    label = f"{what}: {target}" if what else str(target)
    if target.exists() and not target.is_dir():
        raise InputError(f"{label}: exists and is not a folder")
    outs = _CURRENT.get()
    deferred = outs is not None and not _inside_staging_dir(target)
    created = _make_parent(target, label)
    if deferred:
        assert outs is not None
        outs._created.extend(created)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"{label}: cannot write ({exc.strerror or exc})") from None
    _remember(tmp, target)
    _STAGING_DIRS.add(os.path.abspath(tmp))
    try:
        yield tmp
        if deferred:
            assert outs is not None
            outs._stage_dir(tmp, target)
        else:
            _commit_dir(tmp, target)
    except BaseException:
        _STAGING_DIRS.discard(os.path.abspath(tmp))
        shutil.rmtree(tmp, ignore_errors=True)
        if not deferred:
            _remove_empty(created)
        raise


@contextlib.contextmanager
def discard_new_dir_on_error(
    path: str | os.PathLike[str], *, keep_if: Callable[[Path], bool] | None = None
) -> Iterator[Path]:
    """For outputs that must be resumable (a campaign's Parquet parts): if ``path`` does not exist yet
    and the block fails, remove what the block created there, unless ``keep_if(path)`` says it holds
    finished work worth resuming. An existing ``path`` is never touched."""
    target = Path(path)
    existed = target.exists()
    try:
        yield target
    except BaseException:
        if not existed and target.is_dir() and not (keep_if is not None and keep_if(target)):
            shutil.rmtree(target, ignore_errors=True)
        raise


def progress(
    iterable: Iterable[T],
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    enable: bool | None = None,
) -> Iterable[T]:
    """Wrap ``iterable`` in a tqdm progress bar on stderr (shown only when stderr is a terminal
    unless ``enable`` is given)."""
    from tqdm import tqdm

    if enable is None:
        enable = sys.stderr.isatty()
    return tqdm(
        iterable, total=total, desc=desc, unit=unit, disable=not enable, file=sys.stderr, dynamic_ncols=True
    )
