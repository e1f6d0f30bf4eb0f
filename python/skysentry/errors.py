"""Typed exceptions of skysentry.

Every error skysentry raises derives from :class:`SkysentryError` and from the builtin that fits,
so ``except ValueError`` keeps working. The Rust core maps its errors onto these classes.
"""

from __future__ import annotations

__all__ = [
    "DtypeError",
    "InputError",
    "InvalidValueError",
    "ShapeError",
    "SkysentryError",
    "StateError",
]


class SkysentryError(Exception):
    """Base class of every error raised by skysentry."""


class ShapeError(SkysentryError, ValueError):
    """An array has the wrong dimensions, is empty, or its shape changed mid-stream."""


class InvalidValueError(SkysentryError, ValueError):
    """A value is outside its domain (NaN, negative size, probability outside [0, 1], unknown option)."""


class DtypeError(SkysentryError, TypeError):
    """An array has an unsupported dtype, or the dtype changed mid-stream."""


class StateError(SkysentryError, RuntimeError):
    """An operation was called in a state that does not allow it."""


class InputError(SkysentryError, OSError):
    """A file or stream is missing, unreadable, truncated or malformed (the message names it)."""
