"""The campaign on a real Dask cluster (scheduler + two workers started here), one worker killed
mid-campaign: results equal the local run."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skysentry.sim.campaign import CampaignConfig, load_results, run_campaign

SLICE = dict(
    sizes=(5.0, 60.0),
    speeds={5.0: (40.0,), 60.0: (241.0,)},
    cpas=(0.0, 120.0),
    betas=(-75.0, 0.0, 50.0),
    alphas=(0.0, 30.0),
    batch_size=2,
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bin(name: str) -> list[str]:
    exe = Path(sys.executable).with_name(name)
    return [str(exe)] if exe.exists() else [shutil.which(name) or name]


@pytest.fixture
def cluster(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    # slow batches (test hook) so that a worker can be killed while tasks are still pending
    env = {**os.environ, "RAYON_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "SKYSENTRY_TEST_BATCH_DELAY": "0.25"}
    procs = []
    try:
        procs.append(subprocess.Popen(
            [*_bin("dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path,
        ))
        workers = []
        for i in range(2):
            w = subprocess.Popen(
                [*_bin("dask"), "worker", addr, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                 "--name", f"w{i}", "--local-directory", str(tmp_path / f"w{i}")],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path,
                start_new_session=True,
            )
            procs.append(w)
            workers.append(w)
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(addr, timeout="5s") as c:
                    if len(c.scheduler_info()["workers"]) == 2:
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
                try:
                    os.killpg(p.pid, signal.SIGTERM) if p in procs[1:] else p.terminate()
                except ProcessLookupError:
                    pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_equals_local_and_survives_worker_loss(tmp_path, cluster):
    addr, workers = cluster
    cfg = CampaignConfig(**SLICE, seed=11)
    run_campaign(cfg, tmp_path / "local", workers=1, show_progress=False)
    local = load_results(tmp_path / "local").to_pylist()
    killed = []

    def kill_one(_batch: int) -> None:
        if not killed:
            n_parts = len(list((tmp_path / "dask" / "parts").glob("part-*.parquet")))
            os.killpg(workers[0].pid, signal.SIGKILL)  # the worker and its nanny's process group
            killed.append(n_parts)

    info = run_campaign(cfg, tmp_path / "dask", scheduler=addr, show_progress=False, on_batch=kill_one)
    assert killed and killed[0] < 12 // 2  # killed with more than half of the 12 batches pending
    assert info["complete"]
    assert workers[0].wait(timeout=20) != 0
    remote = load_results(tmp_path / "dask").to_pylist()
    assert len(remote) == len(local) == 24
    assert remote == local
