"""Statistical encounters (skysentry campaign sample): the drawn distributions' moments, seeds reproduce,
a small set runs and resumes to the same rows, its summary, bad configuration values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from skysentry.cli import main
from skysentry.decide import speed_bounds
from skysentry.errors import InputError, InvalidValueError
from skysentry.sim.campaign import load_results
from skysentry.sim.sample import SampleConfig, draw_encounters, run_sample, write_sample_summary


def test_distributions_moments():
    cfg = SampleConfig(n=20000, seed=3)
    d = draw_encounters(cfg)
    lr = np.log(d["R_m"])
    a, b = math.log(1.2), math.log(60.0)
    # log-uniform size: ln R uniform on [ln 1.2, ln 60]
    assert lr.min() >= a and lr.max() <= b
    assert abs(lr.mean() - (a + b) / 2) < 0.03 and abs(lr.var() - (b - a) ** 2 / 12) < 0.05
    # speed inside the Section III band of its size, spread over it
    for r, v in zip(d["R_m"][:500], d["V_i_mps"][:500], strict=True):
        lo, _, hi = speed_bounds(float(r))
        assert lo <= v <= hi
    small = d["R_m"] < 5.0
    assert abs(d["V_i_mps"][small].mean() - 25.0) < 0.5  # uniform on the UAV band 10-40 m/s
    # uniform angles, miss distance, own speed: mean and variance of U(lo, hi)
    for key, lo, hi in (("beta_h_deg", -90, 90), ("alpha_v_deg", -30, 30), ("miss_m", 0, 600),
                        ("tau_deg", -180, 180), ("own_speed_mps", 17, 23)):  # fmt: skip
        x = d[key]
        assert x.min() >= lo and x.max() <= hi
        assert abs(x.mean() - (lo + hi) / 2) < 0.02 * (hi - lo)
        assert abs(x.var() / ((hi - lo) ** 2 / 12) - 1) < 0.05


def test_seeds_reproduce():
    a, b = draw_encounters(SampleConfig(n=50, seed=7)), draw_encounters(SampleConfig(n=50, seed=7))
    c = draw_encounters(SampleConfig(n=50, seed=8))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["R_m"], c["R_m"])


def test_run_resume_and_summary(tmp_path):
    cfg = SampleConfig(n=12, seed=2, batch_size=4)
    info = run_sample(cfg, tmp_path / "a", workers=1, show_progress=False, limit_batches=1)
    assert not info["complete"] and info["n_run"] == 4
    info = run_sample(cfg, tmp_path / "a", workers=1, show_progress=False)
    assert info["complete"] and info["n_resumed"] == 4 and info["n_run"] == 8
    run_sample(cfg, tmp_path / "b", workers=2, show_progress=False)
    ra, rb = load_results(tmp_path / "a").to_pylist(), load_results(tmp_path / "b").to_pylist()
    assert len(ra) == 12 and all(r["status"] == "ok" for r in ra)
    for x, y in zip(ra, rb, strict=True):
        assert x["decision"] == y["decision"] and x["min_sep_avoid_m"] == y["min_sep_avoid_m"]
    d = draw_encounters(cfg)
    assert [r["miss_m"] for r in ra] == pytest.approx(list(d["miss_m"]))
    assert all(r["cpa"] == pytest.approx(r["miss_m"] / r["R_m"]) for r in ra)
    md = write_sample_summary(tmp_path / "a")
    assert "risk ratio" in md and "| **all** | 12 |" in md
    assert (tmp_path / "a" / "safety.png").exists()
    with pytest.raises(InputError, match="different campaign"):
        run_sample(SampleConfig(n=12, seed=3, batch_size=4), tmp_path / "a", workers=1, show_progress=False)


@pytest.mark.parametrize(
    "kw",
    [dict(n=0), dict(n=1.5), dict(seed=-1), dict(r_min=10.0, r_max=5.0), dict(r_max=100.0), dict(beta_max_deg=120.0),
     dict(miss_max_m=float("nan")), dict(own_speed_min=25.0), dict(avoidance="bold"), dict(batch_size=0)],
)  # fmt: skip
def test_bad_config(kw):
    with pytest.raises(InvalidValueError):
        SampleConfig(**kw)


def test_bad_config_unknown_key_and_cli(tmp_path, capsys):
    with pytest.raises(InvalidValueError, match="sample config: unknown parameter"):
        SampleConfig.from_dict({"n": 3, "bogus": 1})
    assert main(["campaign", "sample", "--n", "0", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error: argument --n:")
    assert not (tmp_path / "x").exists()


def test_cli_records_the_avoidance_profile(tmp_path, capsys):
    """``campaign sample`` flies the default avoidance (``safe``) unless told otherwise, and says which
    in its ``campaign.json``."""
    for extra, want in (([], "safe"), (["--avoidance", "paper"], "paper")):
        out = tmp_path / want
        argv = [
            "campaign",
            "sample",
            "--n",
            "2",
            "--seed",
            "4",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(out),
        ]
        assert main([*argv, *extra]) == 0
        assert json.loads((out / "campaign.json").read_text())["campaign"]["avoidance"] == want
    capsys.readouterr()


def test_variant_sets_camera_and_decision_and_keeps_legacy_fingerprints():
    from skysentry.sim.core import EncounterConfig
    from skysentry.sim.sample import _points

    d = draw_encounters(SampleConfig(n=3, seed=5))
    for variant, comp, rates in (("paper", False, "image"), ("perspective", True, "min")):
        cfg = SampleConfig(n=3, seed=5, variant=variant)
        for p in _points(cfg, 0, 3, d):
            enc = EncounterConfig.from_dict(json.loads(p["config_json"]))
            assert enc.camera.compensate_size is comp
            assert enc.decision["size_rates"] == rates
    # saved before the field existed: flew the paper's camera, and keeps the fingerprint it was saved with
    import hashlib

    legacy = {k: v for k, v in SampleConfig(n=7).to_dict().items() if k != "variant"}
    old = hashlib.sha256(json.dumps(legacy, sort_keys=True).encode()).hexdigest()[:16]
    assert SampleConfig.from_dict(legacy).variant == "paper"
    assert (
        SampleConfig.from_dict(legacy).fingerprint()
        == old
        == SampleConfig(n=7, variant="paper").fingerprint()
    )
    assert SampleConfig(n=7).variant == "perspective" and SampleConfig(n=7).fingerprint() != old
    with pytest.raises(InvalidValueError, match="variant: unknown value"):
        SampleConfig(variant="best")


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--turbulence", "light"], "--turbulence: not available with campaign sample"),
        (["--pixelization", "full"], "--pixelization: not available with campaign sample"),
        (["--size-measure", "feret"], "--size-measure: not available with campaign sample"),
        (["--perception", "vision"], "--perception: not available with campaign sample"),
        (["--variant", "all"], "--variant: 'all' is not available with campaign sample"),
    ],
)
def test_cli_refuses_table1_only_options(tmp_path, capsys, extra, needle):
    out = tmp_path / "x"
    assert main(["campaign", "sample", "--n", "2", "--no-progress", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error: ") and needle in err[0]
    assert not out.exists()
