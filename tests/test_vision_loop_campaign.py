"""Campaigns with vision in the loop (issue 6, item 3): local workers, resume, failures, Dask, summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from _dask_cluster import dask_cluster
from skysentry.errors import InputError, InvalidValueError
from skysentry.sim.vision import VisionConfig
from skysentry.sim.vision_campaign import (
    VisionCampaignConfig,
    build_vision_grid,
    load_vision_results,
    run_vision_batch,
    run_vision_campaign,
    summarize_vision,
    write_vision_summary,
)

# two short head-on encounters on narrow frames (the trimmed craft looks ~100 px above the target)
TINY = dict(
    sizes=(10.0,),
    speeds={10.0: (64.0,)},
    cpas=(0.0, 20.0),
    betas=(0.0,),
    alphas=(0.0,),
    taus=(0.0,),
    t_before=10.0,
    t_after=1.0,
    batch_size=1,
    vision=VisionConfig(width=192, height=288),
)


def _rows(out: Path) -> list[dict]:
    rows = load_vision_results(out).to_pylist()
    for r in rows:
        r.pop("wall_s")
    return rows


def test_local_campaign_resumes_and_equals_a_fresh_pool_run(tmp_path: Path) -> None:
    cfg = VisionCampaignConfig(**TINY)
    a = tmp_path / "a"
    info1 = run_vision_campaign(cfg, a, workers=1, show_progress=False, limit_batches=1)
    assert info1["n_run"] == 1 and not info1["complete"]
    part0 = a / "parts" / "part-00000.parquet"
    mtime = part0.stat().st_mtime_ns
    info2 = run_vision_campaign(cfg, a, workers=1, show_progress=False)
    assert info2["n_resumed"] == 1 and info2["n_run"] == 1 and info2["complete"]
    assert part0.stat().st_mtime_ns == mtime  # the finished encounter was not redone
    b = tmp_path / "b"
    info3 = run_vision_campaign(cfg, b, workers=2, show_progress=False)  # spawned worker processes
    assert info3["complete"] and info3["n_run"] == 2
    ra, rb = _rows(a), _rows(b)
    assert ra == rb  # deterministic given the seed, whatever the execution
    assert [r["status"] for r in ra] == ["ok", "ok"]
    assert ra[0]["cpa"] == 0.0 and ra[0]["decision"] == "C" and ra[0]["ideal_decision"] == "C"
    assert ra[0]["range_at_detection_m"] > ra[0]["range_at_decision_m"] > 0
    assert ra[0]["nmac_no_avoid"] and ra[0]["avoidance_started"]
    assert ra[0]["n_frames"] == pytest.approx((10.0 + 1.0) / 0.07, abs=2)


def test_summary_table_and_figures(tmp_path: Path) -> None:
    cfg = VisionCampaignConfig(**{**TINY, "cpas": (0.0,), "taus": (0.0, 180.0), "betas": (0.0, 5.0)})
    run_vision_campaign(cfg, tmp_path, workers=1, show_progress=False)
    summary = write_vision_summary(tmp_path)
    for name in ("summary.csv", "summary.md", "detection_ranges.png", "decision_vs_cpa.png", "report.html"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = load_vision_results(tmp_path).to_pylist()
    assert len(rows) == 2 and len(summary) == 1
    s = summary[0]
    assert s["n"] == 2
    assert s["pct_C"] == pytest.approx(100.0 * np.mean([r["decision"] == "C" for r in rows]))
    det = [r["range_at_detection_m"] for r in rows if r["range_at_detection_m"] is not None]
    assert s["median_detection_range_m"] == pytest.approx(float(np.median(det)))
    assert "| 10 | 64 | 0 | 2 |" in (tmp_path / "summary.md").read_text()
    assert summarize_vision(load_vision_results(tmp_path)) == summary
    # the DAA safety metrics of skysentry.sim.safety: per-encounter columns, safety.csv/.png, summary table
    for r in rows:
        assert r["induced_nmac"] == (r["nmac_avoid"] and not r["nmac_no_avoid"])
        assert r["lowc_avoid"] is not None and r["alert"] == (r["decision"] == "C")
    assert (tmp_path / "safety.png").stat().st_size > 0 and (tmp_path / "safety.csv").stat().st_size > 0
    assert "| **all encounters** | 2 |" in (tmp_path / "summary.md").read_text()


def test_failed_encounter_is_recorded_with_its_reason() -> None:
    pt = build_vision_grid(VisionCampaignConfig(**TINY))[0]
    bad = {**pt, "config_json": json.dumps({"bogus_field": 1})}
    (row,) = run_vision_batch([bad])
    assert row["status"] == "failed" and "bogus_field" in row["error"]
    assert row["index"] == pt["index"]


def test_config_json_round_trip_and_unknown_key() -> None:
    import json

    cfg = VisionCampaignConfig(**TINY)
    back = VisionCampaignConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back.to_dict() == cfg.to_dict() and isinstance(back.cpas, tuple)
    with pytest.raises(InvalidValueError, match="vision campaign config: unknown parameter"):
        VisionCampaignConfig.from_dict({**cfg.to_dict(), "bogus": 1})


def test_grid_counter_and_auto_run_length() -> None:
    cfg = VisionCampaignConfig(cpas=(0.0,), betas=(0.0,))
    pts = build_vision_grid(cfg)
    assert len(pts) == 6  # R = 5, 10 with three Table I speeds each
    assert [p["tau_deg"] for p in pts] == [0.0, 90.0, 180.0, -90.0, 0.0, 90.0]
    # "auto": start when f R / Z = 1.5 px, capped to [10, 30] s
    assert cfg.t_before_for(1.2, 20.0, 0.0, 0.0) == pytest.approx(max(600 * 1.2 / 1.5 / 40.0, 10.0))
    assert cfg.t_before_for(10.0, 64.0, 0.0, 0.0) == 30.0
    assert VisionCampaignConfig.from_dict(cfg.to_dict()) == cfg


def test_bad_campaign_inputs(tmp_path: Path) -> None:
    for kw, needle in (
        ({"perception": "psychic"}, "perception"),
        ({"t_before": "soon"}, "t_before"),
        ({"sizes": (7.0,)}, "speeds"),
        ({"batch_size": 0}, "batch_size"),
        ({"cpas": ()}, "cpas"),
        ({"t_before_min": 40.0}, "t_before_min"),
    ):
        with pytest.raises(InvalidValueError, match=needle):
            VisionCampaignConfig(**kw)
    cfg = VisionCampaignConfig(**TINY)
    with pytest.raises(InvalidValueError, match="workers"):
        run_vision_campaign(cfg, tmp_path / "x", workers=0)
    with pytest.raises(InvalidValueError, match="scheduler"):
        run_vision_campaign(cfg, tmp_path / "x", scheduler="http://localhost:1")
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "campaign.json").write_text(json.dumps({"fingerprint": "other"}))
    with pytest.raises(InputError, match="different campaign"):
        run_vision_campaign(cfg, tmp_path / "y", workers=1)
    with pytest.raises(InputError, match="no results"):
        load_vision_results(tmp_path / "empty")


# --- Dask ---------------------------------------------------------------------------------------


def test_dask_cluster_gives_the_local_results(tmp_path: Path) -> None:
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1."""
    cfg = VisionCampaignConfig(**TINY)
    with dask_cluster(tmp_path, n_workers=2) as (addr, _workers):
        info = run_vision_campaign(cfg, tmp_path / "dask", scheduler=addr, show_progress=False)
        assert info["complete"] and info["n_run"] == 2
    local = tmp_path / "local"
    run_vision_campaign(cfg, local, workers=1, show_progress=False)
    assert _rows(tmp_path / "dask") == _rows(local)


def test_campaign_command_repeats_a_campaign_from_its_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import argparse

    from skysentry.sim.vision_campaign import campaign_command

    cfg = VisionCampaignConfig(**{**TINY, "cpas": (0.0,)})
    first = tmp_path / "first"
    run_vision_campaign(cfg, first, workers=1, show_progress=False)
    ns = dict(seed=0, workers=1, scheduler=None, no_progress=True, variant="paper", turbulence="none")
    again = tmp_path / "again"
    args = argparse.Namespace(out=str(again), vision_config=str(first / "campaign.json"), **ns)
    assert campaign_command(args) == 0
    out = capsys.readouterr().out
    assert "vision: 1 encounters (1 run, 0 resumed)" in out and "100 % detected" in out
    assert (again / "report.html").is_file() and (again / "summary.md").is_file()
    assert _rows(again) == _rows(first)
    with pytest.raises(InvalidValueError, match="--variant"):
        campaign_command(
            argparse.Namespace(out=str(again), vision_config=None, **{**ns, "variant": "rectangle"})
        )
    with pytest.raises(InvalidValueError, match="--turbulence"):
        campaign_command(
            argparse.Namespace(out=str(again), vision_config=None, **{**ns, "turbulence": "light"})
        )
    with pytest.raises(InputError, match="no such file"):
        campaign_command(argparse.Namespace(out=str(again), vision_config=str(tmp_path / "nope.json"), **ns))


def test_avoidance_profile_is_part_of_the_configuration(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The vision campaign flies the simulator's default avoidance (``safe``), or the one asked for;
    a configuration saved before the field existed was flown with the paper's turn and reads so."""
    import argparse

    import skysentry.sim.vision_campaign as vc

    cfg = VisionCampaignConfig(**TINY)
    assert cfg.avoidance == "safe"
    p = build_vision_grid(cfg)[0]
    assert json.loads(p["config_json"])["avoidance"]["profile"] == "safe"
    paper = VisionCampaignConfig(**TINY, avoidance="paper")
    assert json.loads(build_vision_grid(paper)[0]["config_json"])["avoidance"]["profile"] == "paper"
    assert paper.fingerprint() != cfg.fingerprint()
    with pytest.raises(InvalidValueError, match="avoidance"):
        VisionCampaignConfig(**TINY, avoidance="swerve")
    # a campaign.json from before the field: the paper's turn
    legacy = {k: v for k, v in cfg.to_dict().items() if k != "avoidance"}
    f = tmp_path / "old.json"
    f.write_text(json.dumps({"campaign": legacy}))
    assert vc.load_vision_campaign_config(f).avoidance == "paper"
    # the command: --avoidance reaches the configuration, with or without --vision-config
    seen = []
    monkeypatch.setattr(
        vc, "run_vision_campaign", lambda c, out, **kw: seen.append(c) or (_ for _ in ()).throw(SystemExit)
    )
    ns = dict(seed=0, workers=1, scheduler=None, no_progress=True, variant="paper", turbulence="none")
    for avoidance, path, want in (
        (None, None, "safe"),
        ("paper", None, "paper"),
        (None, str(f), "paper"),
        ("checked", str(f), "checked"),
    ):
        with pytest.raises(SystemExit):
            vc.campaign_command(
                argparse.Namespace(out=str(tmp_path / "o"), vision_config=path, avoidance=avoidance, **ns)
            )
        assert seen[-1].avoidance == want
    with pytest.raises(InvalidValueError, match="--both-equipped"):
        vc.campaign_command(
            argparse.Namespace(out=str(tmp_path / "o"), vision_config=None, both_equipped=True, **ns)
        )
