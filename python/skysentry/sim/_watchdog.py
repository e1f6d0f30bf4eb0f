"""Parent-death watchdog of campaign worker processes.

A local campaign runs its batches in spawned worker processes. If the main process dies without
cleaning up (SIGKILL, OOM killer), nothing tells the workers: they would stay blocked on their task pipe
for good, each holding its memory, and keep the multiprocessing resource tracker alive too (it waits
for the pipe the workers inherited). :func:`start` runs a daemon thread in the worker that checks every
``interval`` seconds whether the parent is still the process that started it, and ends the worker at
once (``os._exit``) when it is not. Nothing is lost: a batch is written by the parent only after it has
finished, so an interrupted batch is simply run again on resume.
"""

from __future__ import annotations

import os
import threading

__all__ = ["start"]

_started: list[threading.Thread] = []


def _parent_alive(ppid: int) -> bool:
    if os.getppid() != ppid:  # re-parented (to init or a subreaper): the parent is gone
        return False
    try:
        os.kill(ppid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _watch(ppid: int, interval: float) -> None:
    ev = threading.Event()
    while _parent_alive(ppid):
        ev.wait(interval)
    os._exit(1)


def start(interval: float = 0.5) -> None:
    """Start the watchdog thread once per process (call from the pool's initializer)."""
    if _started:
        return
    import multiprocessing

    parent = multiprocessing.parent_process()  # the process that spawned us, even if it died already
    ppid = parent.pid if parent is not None and parent.pid is not None else os.getppid()
    if ppid <= 1:
        return
    t = threading.Thread(target=_watch, args=(ppid, interval), name="skysentry-parent-watchdog", daemon=True)
    t.start()
    _started.append(t)
