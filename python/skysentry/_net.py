"""Reaching a Dask scheduler fast: a refused or silent address is an error in seconds, not after
Dask's own 20–30 s connect timeout, and before any output is written (docs/errors.md)."""

from __future__ import annotations

import socket

from .errors import InputError

__all__ = ["probe_scheduler"]


def probe_scheduler(address: str, timeout: float = 3.0) -> None:
    """Open (and close) a TCP connection to ``tcp://HOST:PORT``; raise :class:`InputError` naming the
    address if it is refused, unreachable or silent for ``timeout`` seconds."""
    hostport = address.removeprefix("tcp://")
    host, _, port = hostport.rpartition(":")
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as exc:
        reason = (
            "no answer" if isinstance(exc, TimeoutError) else (getattr(exc, "strerror", None) or str(exc))
        )
        raise InputError(
            f"--scheduler: cannot reach {address} ({reason}); is the Dask scheduler running?"
        ) from None
