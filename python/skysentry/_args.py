"""Numeric and path checks of command-line options, in one place (``type=`` factories for argparse).

Every option of every ``skysentry`` command that takes a number, a size or an output path uses one
of these, so a value outside its domain is refused before any work starts, with one line that names
the option (argparse prefixes ``argument --NAME:``), e.g.::

    p.add_argument("--frames", type=positive_int(maximum=100_000))
    p.add_argument("--clouds", type=finite_float(0.0, 1.0))
    p.add_argument("--size", type=size_wxh(minimum=8, maximum=16384, max_pixels=64e6))

The factories raise :class:`argparse.ArgumentTypeError`, which the ``skysentry`` parser turns into
``skysentry: error: argument --NAME: …`` and exit status 2 (docs/errors.md).
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = [
    "check_grid",
    "check_pair",
    "PLOT_SUFFIXES",
    "MAX_SEED",
    "finite_float",
    "int_range",
    "output_path",
    "nonneg_int",
    "plot_path",
    "positive_float",
    "positive_int",
    "scheduler_address",
    "probability",
    "seed",
    "size_wxh",
]

#: Image formats matplotlib's Agg/PDF/SVG/PS backends write (``--plot FILE``).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps", ".ps")
#: Largest seed (numpy's SeedSequence and the Rust core take 64-bit seeds).
MAX_SEED = 2**63 - 1


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _fmt(v: float) -> str:
    return f"{v:g}"


def finite_float(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> Callable[[str], float]:
    """A finite number in ``[lo, hi]`` (either end may be open or absent)."""

    def parse(text: str) -> float:
        v = _number(text)
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '≥'} {_fmt(lo)}, got {text!r}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '≤'} {_fmt(hi)}, got {text!r}")
        return v

    parse.__name__ = "number"
    return parse


def positive_float(hi: float | None = None) -> Callable[[str], float]:
    """A finite number > 0 (and ≤ ``hi``)."""
    return finite_float(0.0, hi, lo_open=True)


def probability(text: str) -> float:
    """A probability in [0, 1]."""
    return finite_float(0.0, 1.0)(text)


def int_range(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An integer in ``[lo, hi]`` (decimal digits only: ``1e3`` and ``2.5`` are refused)."""

    def parse(text: str) -> int:
        s = text.strip()
        if not re.fullmatch(r"[+-]?\d+", s):
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
        v = int(s)
        if lo is not None and v < lo:
            raise argparse.ArgumentTypeError(f"must be ≥ {lo}, got {text!r}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"must be ≤ {hi}, got {text!r}")
        return v

    parse.__name__ = "integer"
    return parse


def positive_int(maximum: int | None = None) -> Callable[[str], int]:
    """An integer ≥ 1 (and ≤ ``maximum``)."""
    return int_range(1, maximum)


def nonneg_int(maximum: int | None = None) -> Callable[[str], int]:
    """An integer ≥ 0 (and ≤ ``maximum``)."""
    return int_range(0, maximum)


def seed(text: str) -> int:
    """A random seed: an integer in [0, 2⁶³ − 1]."""
    return int_range(0, MAX_SEED)(text)


def size_wxh(
    *, minimum: int = 1, maximum: int = 65536, max_pixels: float = 2**26
) -> Callable[[str], tuple[int, int]]:
    """``WIDTHxHEIGHT`` with each side in ``[minimum, maximum]`` and at most ``max_pixels`` pixels (a
    cap on memory: a float32 frame of 2²⁶ pixels is 256 MiB, and a detector holds several)."""

    def parse(text: str) -> tuple[int, int]:
        m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
        if not m:
            raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT (e.g. 640x480), got {text!r}")
        w, h = int(m.group(1)), int(m.group(2))
        if min(w, h) < minimum or max(w, h) > maximum:
            raise argparse.ArgumentTypeError(
                f"each side must be between {minimum} and {maximum} pixels, got {text!r}"
            )
        if w * h > max_pixels:
            raise argparse.ArgumentTypeError(
                f"{w}x{h} is {w * h:,} pixels, more than the {int(max_pixels):,} allowed (memory)"
            )
        return w, h

    parse.__name__ = "size"
    return parse


def output_path(text: str) -> str:
    """An output file path that can be created: not a folder, below a folder (checked before any work
    is done, so a long run does not end in a refused write)."""
    p = Path(text)
    if not text or text.endswith(("/", "\\")) or p.name in ("", ".", "..") or p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} names a folder, expected a file name")
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: cannot write there, {str(parent)!r} is not a folder")
    return text


def plot_path(text: str) -> str:
    """An output image path whose suffix matplotlib can write (checked before any work is done)."""
    output_path(text)
    suffix = Path(text).suffix.lower()
    if suffix not in PLOT_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"{text!r}: unsupported image format {suffix or '(no suffix)'!r} "
            f"(expected one of {', '.join(PLOT_SUFFIXES)})"
        )
    return text


def _invalid(message: str) -> Exception:
    from .errors import InvalidValueError

    return InvalidValueError(message)


def check_pair(option: str, values: Sequence[float]) -> None:
    """``MIN MAX`` given to ``option``: MIN ≤ MAX."""
    lo, hi = values
    if lo > hi:
        raise _invalid(f"{option}: MIN {lo:g} is larger than MAX {hi:g}")


def check_grid(
    option: str, values: Sequence[float], *, positive: bool = False, max_points: int = 100_000
) -> None:
    """``START STEP STOP`` given to ``option``: STEP > 0, START ≤ STOP, at most ``max_points`` points
    (and START > 0 with ``positive``)."""
    start, step, stop = values
    if step <= 0:
        raise _invalid(f"{option}: STEP must be > 0, got {step:g}")
    if start > stop:
        raise _invalid(f"{option}: START {start:g} is larger than STOP {stop:g}")
    if positive and start <= 0:
        raise _invalid(f"{option}: START must be > 0, got {start:g}")
    n = (stop - start) / step + 1
    if n > max_points:
        raise _invalid(f"{option}: {n:.3g} points, more than {max_points:,} (use a larger STEP)")


def scheduler_address(text: str) -> str:
    """A Dask scheduler address ``tcp://HOST:PORT`` (PORT in 1–65535)."""
    m = re.fullmatch(r"tcp://([^\s:/]+|\[[0-9a-fA-F:]+\]):(\d{1,5})", text.strip())
    if not m or not 1 <= int(m.group(2)) <= 65535:
        raise argparse.ArgumentTypeError(f"expected tcp://HOST:PORT, got {text!r}")
    return text.strip()
