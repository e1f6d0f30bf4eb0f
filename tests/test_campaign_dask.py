"""The campaign on a real Dask cluster (scheduler + two workers started here), one worker killed
mid-campaign: results equal the local run."""

from __future__ import annotations

import os
import signal

import pytest

from _dask_cluster import dask_cluster
from skysentry.sim.campaign import CampaignConfig, load_results, run_campaign

SLICE = dict(
    sizes=(5.0, 60.0),
    speeds={5.0: (40.0,), 60.0: (241.0,)},
    cpas=(0.0, 120.0),
    betas=(-75.0, 0.0, 50.0),
    alphas=(0.0, 30.0),
    batch_size=2,
)


@pytest.fixture
def cluster(tmp_path):
    # slow batches (test hook) so that a worker can be killed while tasks are still pending
    with dask_cluster(tmp_path, n_workers=2, env={"SKYSENTRY_TEST_BATCH_DELAY": "0.25"}) as (addr, workers):
        yield addr, workers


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
