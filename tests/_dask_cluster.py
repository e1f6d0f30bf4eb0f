"""A real Dask cluster for tests: one ``dask scheduler`` and N ``dask worker`` processes on 127.0.0.1,
each started by the test itself (own session, so a worker and its nanny can be killed together)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bin(name: str) -> list[str]:
    exe = Path(sys.executable).with_name(name)
    return [str(exe)] if exe.exists() else [shutil.which(name) or name]


@contextlib.contextmanager
def dask_cluster(
    workdir: Path, *, n_workers: int = 2, env: Mapping[str, str] | None = None, timeout: float = 60.0
) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """Start the cluster, wait until every worker has registered, yield ``(address, worker processes)``,
    and stop everything afterwards (SIGTERM to each process group, SIGKILL if it does not exit)."""
    from distributed import Client

    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    penv = {**os.environ, "RAYON_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **(env or {})}
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=penv, cwd=workdir, start_new_session=True)
    procs: list[subprocess.Popen[bytes]] = []
    workers: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(
            subprocess.Popen(
                [*_bin("dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet
            )
        )
        for i in range(n_workers):
            w = subprocess.Popen(
                [*_bin("dask"), "worker", addr, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                 "--name", f"w{i}", "--local-directory", str(workdir / f"w{i}")],
                **quiet,
            )  # fmt: skip
            procs.append(w)
            workers.append(w)
        deadline = time.time() + timeout
        while True:
            try:
                with Client(addr, timeout="5s") as c:
                    if len(c.scheduler_info()["workers"]) == n_workers:
                        break
            except OSError:
                pass
            if time.time() > deadline:
                raise RuntimeError("Dask cluster did not start")
            time.sleep(0.5)
        yield addr, workers
    finally:
        for p in procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
