"""The outputs of ``skysentry watch`` off the frame path: writer threads behind bounded queues.

Encoding an event as JSON, drawing and encoding an annotated video frame (FFV1 at 1920 × 1080 costs
tens of milliseconds) and collecting AOT entries have nothing to do with the alert, so the loop hands
them to an :class:`OutputWorker` and goes on with the next frame; only the MAVLink send stays on the
frame path (docs/onboard.md §5, docs/performance.md "Issue 14"). :class:`~skysentry.onboard.watch.Watch`
runs two: one for the events and AOT entries, one for the annotated video, so that a slow video encoder
never holds up the events.

* Work runs in submission order, so the events file keeps its order (``start`` … ``stop``).
* The queue is bounded (``maxsize`` items). When it is full, work submitted with ``droppable=True`` (the
  annotated video's frames) is dropped and counted in :attr:`OutputWorker.dropped`, so a writer slower
  than the camera costs recorded frames, not latency; other work (events, AOT entries: small) waits for
  room, counted in :attr:`OutputWorker.waits` / :attr:`OutputWorker.wait_s`.
* The first exception raised by a piece of work stops the worker's work and is raised again in the
  submitting thread by the next :meth:`OutputWorker.submit` or by :meth:`OutputWorker.close` (an output
  that cannot be written is an error of the run, never a silent loss).
* :meth:`OutputWorker.close` (also on Ctrl-C) runs everything still queued, so every output is complete
  when the run returns.
* The writer thread lowers its own scheduling priority by ``nice`` (Linux: a thread is a task with its
  own nice value, inherited by the threads it starts, e.g. the video encoder's), so that on a machine
  with few cores the frame path gets the CPU first and the writer the time left over.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["OutputWorker"]


class OutputWorker:
    """Run output work in order on a writer thread (module docstring).

    Parameters
    ----------
    maxsize : int
        Queue bound (items).
    nice : int
        Added to the writer thread's nice value (0: unchanged; ignored where the platform has none).
    """

    def __init__(self, maxsize: int = 32, *, nice: int = 10) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize: must be >= 1, got {maxsize}")
        self._q: queue.Queue[tuple[Callable[..., Any], tuple[Any, ...]] | None] = queue.Queue(maxsize)
        self.error: BaseException | None = None
        self.failed = False
        self.dropped = 0
        self.waits = 0
        self.wait_s = 0.0
        self.done = 0
        self._closed = False
        self._nice = int(nice)
        self._thread = threading.Thread(target=self._run, name="watch-outputs", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        if self._nice and hasattr(os, "setpriority"):
            with contextlib.suppress(OSError):
                tid = threading.get_native_id()
                os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + self._nice)
        while True:
            item = self._q.get()
            if item is None:
                return
            if self.failed:
                continue  # after a failure: drain without writing
            fn, args = item
            try:
                fn(*args)
                self.done += 1
            except BaseException as exc:  # noqa: BLE001 - handed to the submitting thread
                self.failed = True
                self.error = exc

    def _raise(self) -> None:
        if self.error is not None:
            exc, self.error = self.error, None
            raise exc

    def submit(self, fn: Callable[..., Any], *args: Any, droppable: bool = False) -> bool:
        """Queue ``fn(*args)``; False when it was dropped (``droppable`` and the queue full)."""
        self._raise()
        if self._closed:
            raise RuntimeError("OutputWorker: submit after close")
        try:
            self._q.put_nowait((fn, args))
            return True
        except queue.Full:
            if droppable:
                self.dropped += 1
                return False
        t0 = time.monotonic()
        self._q.put((fn, args))
        self.waits += 1
        self.wait_s += time.monotonic() - t0
        return True

    def close(self) -> None:
        """Run what is queued, stop the thread, and raise the first error of the work, if any."""
        if not self._closed:
            self._closed = True
            self._q.put(None)
            self._thread.join()
        self._raise()

    def counters(self) -> dict[str, Any]:
        return {"done": self.done, "dropped": self.dropped, "waits": self.waits, "wait_s": self.wait_s}
