"""Campaign tests: the CPA <= 20 slice is 100 % C, resume after interruption, a dead local worker,
failed encounters kept, Table I layout, bad input."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest

from skysentry.cli import main
from skysentry.errors import InputError, InvalidValueError
from skysentry.sim.campaign import (
    CampaignConfig,
    build_grid,
    load_results,
    paper_table1,
    run_campaign,
    summarize,
    write_summary,
)

SLICE = dict(
    sizes=(1.2, 20.0),
    speeds={1.2: (23.0,), 20.0: (145.0,)},
    cpas=(0.0, 10.0, 20.0),
    betas=(-50.0, 0.0, 75.0),
    alphas=(-15.0, 30.0),
    batch_size=6,
)


def _rows(out):
    return load_results(out).to_pylist()


def test_grid_size_and_tau_counter():
    full = build_grid(CampaignConfig())
    assert len(full) == 6 * 3 * 5 * 7 * 5 == 3150
    assert [p["tau_deg"] for p in full[:6]] == [0.0, 90.0, 180.0, -90.0, 0.0, 90.0]
    assert {p["beta_h_deg"] for p in full} == {-75.0, -50.0, -25.0, 0.0, 25.0, 50.0, 75.0}
    assert {p["alpha_v_deg"] for p in full} == {-30.0, -15.0, 0.0, 15.0, 30.0}
    paper = paper_table1()
    assert paper[(40.0, 133.0)][120.0] == 51.4 and len(paper) == 18


def test_config_json_round_trip_and_unknown_key():
    import json

    cfg = CampaignConfig(**SLICE, seed=3)
    back = CampaignConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg and isinstance(back.sizes, tuple) and all(isinstance(k, float) for k in back.speeds)
    with pytest.raises(InvalidValueError, match="campaign config: unknown parameter"):
        CampaignConfig.from_dict({**cfg.to_dict(), "bogus": 1})


def test_slice_all_collision_for_small_cpa(tmp_path):
    cfg = CampaignConfig(**SLICE)
    info = run_campaign(cfg, tmp_path / "a", workers=2, show_progress=False)
    assert info["complete"] and info["n_run"] == 36
    rows = _rows(tmp_path / "a")
    assert len(rows) == 36 and all(r["status"] == "ok" for r in rows)
    assert all(r["decision"] == "C" for r in rows)  # Table I: 100 % C for CPA <= 20
    summary = write_summary(tmp_path / "a")
    assert all(s["pct_C_cpa_0"] == s["pct_C_cpa_10"] == s["pct_C_cpa_20"] == 100.0 for s in summary)
    assert (tmp_path / "a" / "summary.md").read_text().count("100.0 / 100") == 6
    assert (tmp_path / "a" / "campaign.json").exists()
    # safety metrics: per-encounter Parquet columns, safety.csv/.png, the safety table in summary.md
    for r in rows:
        assert r["induced_nmac"] == (r["nmac_avoid"] and not r["nmac_no_avoid"])
        assert r["alert"] and r["sep_change_m"] == pytest.approx(r["min_sep_avoid_m"] - r["min_sep_no_avoid_m"])
    md = (tmp_path / "a" / "summary.md").read_text()
    assert "risk ratio" in md and "**all encounters** | 36 |" in md
    assert (tmp_path / "a" / "safety.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "a" / "safety.csv").read_text().count("\n") == 1 + 6


def test_resume_after_interruption_and_dead_worker(tmp_path, monkeypatch):
    cfg = CampaignConfig(**SLICE, seed=5)
    run_campaign(cfg, tmp_path / "ref", workers=1, show_progress=False)
    ref = _rows(tmp_path / "ref")
    # interrupted after 2 batches, then resumed: nothing redone, nothing lost
    first = run_campaign(cfg, tmp_path / "b", workers=1, show_progress=False, limit_batches=2)
    assert not first["complete"] and first["n_run"] == 12
    parts_before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "b" / "parts").iterdir()}
    # a worker dies once mid-run: the pool is rebuilt and the batch resubmitted
    monkeypatch.setenv("SKYSENTRY_TEST_CRASH_ONCE", str(tmp_path / "crashed"))
    second = run_campaign(cfg, tmp_path / "b", workers=2, show_progress=False)
    assert (tmp_path / "crashed").exists() and second["pool_restarts"] >= 1
    assert second["complete"] and second["n_run"] == 24 and second["n_resumed"] == 12
    for name, mtime in parts_before.items():
        assert (tmp_path / "b" / "parts" / name).stat().st_mtime_ns == mtime
    assert _rows(tmp_path / "b") == ref  # deterministic given the seed


def test_failed_encounters_are_recorded(tmp_path):
    cfg = CampaignConfig(**{**SLICE, "cpas": (0.0,)}, decision={"size_rule": "sometimes"})
    run_campaign(cfg, tmp_path, workers=1, show_progress=False)
    rows = _rows(tmp_path)
    assert len(rows) == 12 and all(r["status"] == "failed" for r in rows)
    assert all("size_rule" in r["error"] for r in rows)
    assert summarize(load_results(tmp_path))[0]["failed_cpa_0"] == 6
    assert pq.read_table(next((tmp_path / "parts").iterdir())).num_rows == 6


def test_other_campaign_in_same_dir_rejected(tmp_path):
    run_campaign(CampaignConfig(**{**SLICE, "cpas": (0.0,)}), tmp_path, workers=1, show_progress=False)
    with pytest.raises(InputError, match="different campaign"):
        run_campaign(CampaignConfig(**{**SLICE, "cpas": (10.0,)}), tmp_path, workers=1, show_progress=False)


@pytest.mark.parametrize(
    "kw", [{"variant": "sideways"}, {"seed": -1}, {"batch_size": 0}, {"sizes": (3.0,)}]
)
def test_bad_campaign_config(kw):
    with pytest.raises(InvalidValueError):
        CampaignConfig(**kw)


def test_cli_bad_arguments(tmp_path, capsys):
    assert main(["campaign", "table1", "--out", str(tmp_path), "--scheduler", "http://x:1"]) == 2
    assert "scheduler" in capsys.readouterr().err
    assert main(["campaign", "table1", "--out", str(tmp_path / "w"), "--workers", "0"]) == 2
    assert main(["campaign", "table1", "--out", str(tmp_path), "--variant", "nope"]) == 2


def test_resume_after_killed_process(tmp_path):
    """A campaign process killed mid-run (SIGKILL) leaves only complete parts; the resumed run
    redoes none of them and gives the same rows as an uninterrupted run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    big = dict(sizes=(60.0,), speeds={60.0: (205.0, 241.0, 257.0)}, cpas=(0.0, 10.0, 20.0, 60.0, 120.0),
               alphas=(-30.0, 0.0, 30.0), batch_size=5, seed=2)
    out = tmp_path / "killed"
    code = (
        "from skysentry.sim.campaign import CampaignConfig, run_campaign\n"
        f"run_campaign(CampaignConfig(**{big!r}), {str(out)!r}, workers=1, show_progress=False)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    try:
        deadline = time.time() + 60
        while not list(out.glob("parts/part-*.parquet")):
            assert time.time() < deadline and proc.poll() is None
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    done = {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("part-*.parquet")}
    n_batches = 315 // 5
    assert 0 < len(done) < n_batches
    info = run_campaign(CampaignConfig(**big), out, workers=2, show_progress=False)
    assert info["complete"] and info["n_resumed"] == 5 * len(done) and info["n_run"] == 315 - 5 * len(done)
    for name, mtime in done.items():
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    run_campaign(CampaignConfig(**big), tmp_path / "ref", workers=2, show_progress=False)
    assert load_results(out).to_pylist() == load_results(tmp_path / "ref").to_pylist()
