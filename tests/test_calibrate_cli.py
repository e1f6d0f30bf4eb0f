"""``skysentry calibrate``, ``evaluate --thresholds``, ``detect --thresholds`` and the thresholds file, end
to end on tiny data sets written to disk (the real detector), and their bad inputs."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysentry.cli import main
from skysentry.detect import DetectorConfig
from skysentry.detect.thresholds_file import (
    detector_fingerprint,
    load_thresholds,
    shipped_thresholds_path,
    write_thresholds,
)
from skysentry.errors import InputError, InvalidValueError
from skysentry.evaluate import read_statistics
from skysentry.evaluate.calibrate import calibrate_rule
from skysentry.evaluate.dataset import load_dataset
from skysentry.evaluate.zfa import RuleTrack

META = {"fps": 10.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
H, W, N = 40, 56, 24


def write_seq(root: Path, name: str, *, onset: int | None, seed: int, blob: bool = False) -> Path:
    rng = np.random.default_rng(seed)
    seq = root / name
    (seq / "frames").mkdir(parents=True)
    rows = ["frame,present,x,y,w,h,range_m"]
    for k in range(N):
        img = 180 + rng.normal(0, 1.0, (H, W))
        if blob:
            img[8:11, 40:43] -= 14
        if onset is not None and k >= onset:
            r, c = 24 - (k - onset) // 8, 20
            img[r, c] -= 25
            rows.append(f"{k},1,{c},{r},1,1,{3000 - 85 * (k - onset)}")
        else:
            rows.append(f"{k},0,,,,,")
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), np.clip(np.rint(img), 0, 255).astype(np.uint8))
    (seq / "truth.csv").write_text("\n".join(rows) + "\n")
    (seq / "meta.json").write_text(json.dumps(META))
    return seq


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("cal")
    a, b = root / "dev", root / "real"
    write_seq(a, "a_target", onset=8, seed=1)
    write_seq(a, "b_clutter", onset=None, seed=2, blob=True)
    write_seq(b, "a_target", onset=4, seed=3, blob=True)  # same name in the other set
    write_seq(b, "c_clutter", onset=None, seed=4)
    return root, a, b


def _run(capsys, *argv):
    rc = main([str(x) for x in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_calibrate_pools_data_sets_and_records_everything(sets, tmp_path, capsys):
    root, a, b = sets
    out = tmp_path / "th.json"
    stats = tmp_path / "ev"
    rc, text, err = _run(capsys, "calibrate", a, b, "--far", 0, "--out", out, "--border", 2, "--folds", 2)
    assert rc == 0, err
    rec = json.loads(out.read_text())
    assert rec["format"] == "skysentry-thresholds" and rec["skysentry_version"]
    assert [d["name"] for d in rec["datasets"]] == ["dev", "real"] and rec["sequences"] == 4
    assert rec["hours"] == pytest.approx(4 * N / 10.0 / 3600.0)
    assert rec["detector"] == detector_fingerprint(DetectorConfig())
    assert rec["evaluate"]["border"] == 2 and rec["polarities"] == ["dark"] and rec["far_per_hour"] == 0.0
    assert rec["cross_validation"]["folds"] == 2 and "held-out" in text
    # R = 0: each threshold is the next float above the largest off-target statistic of the pooled
    # statistics (recomputed here from the tables `evaluate --out` writes)
    largest = {}
    for ds in (a, b):
        rc, _, err = _run(capsys, "evaluate", ds, "--border", 2, "--out", stats / ds.name)
        assert rc == 0, err
        for seq in load_dataset(ds).sequences:
            tab = read_statistics(stats / ds.name / "stats" / f"{seq.name}.csv")
            t = seq.truth
            for rule, col, rc_ in (("greedy1", "greedy1", "greedy1"), ("isd", "isd_log10", "isd"),
                                   ("baseline", "baseline", "baseline")):  # fmt: skip
                row, colp = tab[f"{rc_}_row"], tab[f"{rc_}_col"]
                hw = np.where(np.isfinite(t.w), t.w / 2, 0) + 3.0
                with np.errstate(invalid="ignore"):
                    ok = t.present & (np.abs(colp - t.x) <= hw) & (np.abs(row - t.y) <= hw)
                wrong = tab[col][~ok]
                if wrong.size:
                    largest[rule] = max(largest.get(rule, -math.inf), float(wrong.max()))
    for rule, v in largest.items():
        assert rec["thresholds"][rule] == float(np.nextafter(v, np.inf)), rule
    th = load_thresholds(out)
    assert th.detector_thresholds()["isd_log10"] == rec["thresholds"]["isd"]
    # the real profile declares its single-frame rule (the fused alarm); a paper-profile file's is not a rule
    assert th.detector_thresholds()["baseline"] == rec["thresholds"]["baseline"]
    paper = dataclasses.replace(th, detector={**th.detector, "profile": "paper"})
    assert "baseline" not in paper.detector_thresholds() and "greedy1" in paper.detector_thresholds()


def test_evaluate_with_thresholds_and_refusal(sets, tmp_path, capsys):
    root, a, b = sets
    out = tmp_path / "th.json"
    assert _run(capsys, "calibrate", a, "--far", 0, "--out", out, "--border", 2)[0] == 0
    ev = tmp_path / "ev"
    rc, text, err = _run(capsys, "evaluate", a, "--border", 2, "--thresholds", out, "--out", ev)
    assert rc == 0, err
    assert "at fixed thresholds" in text
    fixed = {r["rule"]: r for r in _csv(ev / "fixed_summary.csv")}
    zfa = {(r["rule"], r["view"]): r for r in _csv(ev / "summary.csv")}
    for rule in ("greedy1", "greedy2", "isd", "baseline"):
        # at R = 0, on the calibration set, the fixed threshold is the continuous ZFA threshold
        assert float(fixed[rule]["threshold"]) == float(zfa[(rule, "continuous")]["zfa_threshold"])
        assert int(fixed[rule]["fa_events"]) == 0
        assert fixed[rule]["detected"] == zfa[(rule, "continuous")]["detected"]
    for f in ("curve.csv", "curve.png", "review.html", "fixed_per_sequence.csv"):
        assert (ev / f).is_file()
    # another detector configuration is refused, with the difference named, unless forced
    rc, _, err = _run(capsys, "evaluate", a, "--border", 2, "--se", "rect:3", "--thresholds", out)
    assert rc == 2 and err.count("\n") == 1
    assert "another detector configuration" in err and "se" in err and "--force-thresholds" in err
    rc, _, err = _run(capsys, "evaluate", a, "--border", 3, "--thresholds", out)
    assert rc == 2 and "evaluate.border" in err
    rc, _, err = _run(capsys, "evaluate", a, "--border", 2, "--se", "rect:3", "--thresholds", out,
                      "--force-thresholds")  # fmt: skip
    assert rc == 0 and "warning" in err and "se" in err
    rc, _, err = _run(capsys, "evaluate", a, "--border", 2, "--rules", "greedy1", "--thresholds", out)
    assert rc == 0, err


def test_detect_reads_the_thresholds_file(sets, tmp_path, capsys):
    root, a, b = sets
    out = tmp_path / "th.json"
    assert _run(capsys, "calibrate", a, "--far", 0, "--out", out)[0] == 0
    saved = tmp_path / "cfg.json"
    frames = a / "a_target" / "frames"
    rc, _, err = _run(capsys, "detect", frames, "--thresholds", out, "--save-config", saved, "--no-progress")
    assert rc == 0, err
    rec = json.loads(out.read_text())
    used = DetectorConfig.load(saved).thresholds
    assert used == {
        "greedy1": rec["thresholds"]["greedy1"],
        "greedy2": rec["thresholds"]["greedy2"],
        "isd_log10": rec["thresholds"]["isd"],
        "baseline": rec["thresholds"]["baseline"],  # the real profile declares its single-frame rule
    }
    rc, _, err = _run(capsys, "detect", frames, "--thresholds", out, "--threshold", "greedy1=0.5",
                      "--save-config", saved, "--no-progress")  # fmt: skip
    assert rc == 0 and DetectorConfig.load(saved).thresholds["greedy1"] == 0.5
    rc, _, err = _run(capsys, "detect", frames, "--thresholds", out, "--p-exit", "0.02")
    assert rc == 2 and "another detector configuration" in err and "p_exit" in err
    rc, _, err = _run(capsys, "detect", frames, "--thresholds", out, "--polarity", "bright")
    assert rc == 2 and "polarity" in err
    rc, _, err = _run(capsys, "detect", frames, "--thresholds", out, "--polarity", "bright",
                      "--force-thresholds", "--no-progress")  # fmt: skip
    assert rc == 0 and "warning" in err


def test_bad_input_one_line_exit_2_no_file(sets, tmp_path, capsys):
    root, a, b = sets
    out = tmp_path / "th.json"
    cases = [
        (["--far", "-1"], "--far"),
        (["--far", "nan"], "--far"),
        (["--far", "1", "--rules", "greedy1,greedy9"], "greedy9"),
        (["--far", "1", "--folds", "1"], "--folds"),
        (["--far", "1", "--folds", "3"], "only 2 sequence"),
        (["--far", "1", "--gap", "-2"], "--gap"),
        (["--far", "1", "--se", "hex:3"], "se"),
    ]
    for extra, word in cases:
        rc, _, err = _run(capsys, "calibrate", a, "--out", out, *extra)
        assert rc == 2 and err.startswith("skysentry: error:") and err.count("\n") == 1, (extra, err)
        assert word in err, (extra, err)
        assert not out.exists() and not list(tmp_path.glob(".th.*")), extra
    rc, _, err = _run(capsys, "calibrate", tmp_path / "nowhere", "--far", 1, "--out", out)
    assert rc == 2 and "nowhere" in err and not out.exists()
    rc, _, err = _run(capsys, "calibrate", a, "--far", 1, "--out", tmp_path / "th.txt")
    assert rc == 2 and ".json" in err
    # malformed thresholds files
    good = tmp_path / "good.json"
    assert _run(capsys, "calibrate", a, "--far", 0, "--out", good)[0] == 0
    rec = json.loads(good.read_text())
    bad = tmp_path / "bad.json"
    for text, word in [
        ("{not json", "not a readable JSON"),
        ("[]", "not a skysentry thresholds file"),
        (json.dumps({**rec, "thresholds": {"greedy7": 1.0}}), "greedy7"),
        (json.dumps({**rec, "thresholds": {"greedy1": "high"}}), "thresholds[greedy1]"),
        (json.dumps({**rec, "format_version": 99}), "format_version"),
        (json.dumps({k: v for k, v in rec.items() if k != "detector"}), "'detector'"),
        (json.dumps({**rec, "far_per_hour": -1}), "far_per_hour"),
    ]:
        bad.write_text(text)
        for cmd in (["evaluate", a], ["detect", a / "a_target" / "frames"]):
            rc, _, err = _run(capsys, *cmd, "--thresholds", bad)
            assert rc == 2 and err.count("\n") == 1 and word in err and str(bad) in err, (cmd, text, err)
    rc, _, err = _run(capsys, "evaluate", a, "--thresholds", tmp_path / "missing.json")
    assert rc == 2 and "missing.json" in err
    with pytest.raises(InputError, match="no such thresholds file"):
        load_thresholds(tmp_path / "missing.json")
    rc, _, err = _run(capsys, "evaluate", a, "--force-thresholds")
    assert rc == 2 and "--thresholds" in err


def test_thresholds_file_round_trip_and_infinite_thresholds(tmp_path):
    tr = RuleTrack(stat=np.array([0.5, 0.7]), row=np.array([1.0, 1.0]), col=np.array([1.0, 1.0]))
    from skysentry.evaluate.dataset import Truth

    t = Truth(present=np.array([True, True]), x=np.ones(2), y=np.ones(2), w=np.ones(2), h=np.ones(2),
              range_m=np.full(2, np.nan))  # fmt: skip
    cal = calibrate_rule("greedy1", {"s": tr}, {"s": t}, {"s": 10.0}, far=0.0, margin=3.0)
    assert cal.threshold == -math.inf  # never off target: no false alarm possible
    rec = {
        "format": "skysentry-thresholds", "format_version": 1, "far_per_hour": 0.0,
        "detector": detector_fingerprint(DetectorConfig()), "evaluate": {}, "polarities": ["dark"],
        "thresholds": {"greedy1": cal.threshold, "isd": 0.1 + 0.2}, "in_sample": {"x": math.nan},
    }  # fmt: skip
    p = write_thresholds(tmp_path / "t.json", rec)
    text = p.read_text()
    assert '"-inf"' in text and "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON {c}"))
    th = load_thresholds(p)
    assert th.thresholds == {"greedy1": -math.inf, "isd": 0.1 + 0.2}  # exact round trip
    d = th.detector_thresholds()
    # -inf (no false alarm possible) becomes the lowest value of the statistic: it declares on every frame
    assert d["isd_log10"] == 0.30000000000000004 and d["greedy1"] == 0.0
    DetectorConfig(thresholds=d)  # the detector accepts them
    assert th.check(DetectorConfig(polarity="dark")) == []
    with pytest.raises(InvalidValueError, match="scale"):
        th.check(DetectorConfig(scale=0.5))
    assert th.check(DetectorConfig(scale=0.5), force=True) == ["scale: file 1.0, here 0.5"]
    with pytest.raises(InputError, match="format"):
        write_thresholds(tmp_path / "u.json", {**rec, "format": "other"})
    assert not (tmp_path / "u.json").exists()


def test_shipped_thresholds_file_is_package_data():
    p = shipped_thresholds_path()
    assert p.name == "thresholds_real.json" and p.parent.name == "data" and p.parent.parent.name == "detect"
    th = load_thresholds(p)  # shipped: it loads and names its calibration data and configuration
    assert th.record["datasets"] and th.record["hours"] > 0 and th.thresholds
    assert set(th.thresholds) >= {"greedy1", "greedy2", "isd"} and th.detector["se"]
    assert "calibrate" in (Path(__file__).parents[1] / "scripts" / "calibrate_defaults.sh").read_text()


def _csv(path: Path) -> list[dict[str, str]]:
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_statistics_cache_reuses_only_identical_runs(sets, tmp_path, monkeypatch):
    from skysentry.evaluate import EvaluateConfig, evaluate_dataset, runner

    root, a, b = sets
    cache = tmp_path / "cache"
    cfg = EvaluateConfig(border=2)
    first = evaluate_dataset(a, cfg, stats_cache=cache)
    assert len(list(cache.glob("*.csv"))) == 2 and len(list(cache.glob("*.json"))) == 2
    calls = []
    real = runner.extract_statistics

    def counting(seq, c):
        calls.append(seq.name)
        return real(seq, c)

    monkeypatch.setattr(runner, "extract_statistics", counting)
    again = evaluate_dataset(a, cfg, stats_cache=cache)
    assert calls == []  # every table from the cache ...
    for name, per_rule in first.tracks.items():  # ... identical to the detector's
        for rule, tr in per_rule.items():
            t2 = again.tracks[name][rule]
            assert np.array_equal(tr.stat, t2.stat, equal_nan=True) and np.array_equal(tr.row, t2.row)
    assert again.masks == first.masks
    evaluate_dataset(a, EvaluateConfig(border=2, detector={"se": "rect:3"}), stats_cache=cache)
    assert sorted(calls) == ["a_target", "b_clutter"]  # another detector configuration: run again
    calls.clear()
    evaluate_dataset(a, EvaluateConfig(border=3), stats_cache=cache)
    assert len(calls) == 2  # another border
    calls.clear()
    evaluate_dataset(a, EvaluateConfig(border=2, rules=("greedy1",)), stats_cache=cache)
    assert calls == []  # the rules scored do not change the tables
    (a / "a_target" / "truth.csv").touch()
    seq_dir = a / "a_target" / "frames"
    import os

    st = seq_dir.stat()
    os.utime(seq_dir, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # the frames changed
    evaluate_dataset(a, cfg, stats_cache=cache)
    assert calls == ["a_target"]
    calls.clear()
    evaluate_dataset(a, EvaluateConfig(border=3), stats_cache=cache)
    assert calls == ["a_target"]  # configurations live side by side; only the changed frames rerun


def test_thresholds_file_values_checked_and_a_far_threshold_still_reviews(sets, tmp_path, capsys):
    """A hand-edited file: a threshold outside its statistic's range, or a NaN/negative ``gap_s`` or
    ``margin``, is one error line naming the file (1e308 for Greedy 1 used to end in 'cannot convert
    float infinity to integer' from a plot); a single-frame threshold of 1e308 is in range (it never
    declares) and the review page is drawn without it (its axis used to overflow matplotlib)."""
    root, a, b = sets
    out = tmp_path / "th.json"
    assert _run(capsys, "calibrate", a, "--far", 0, "--out", out, "--border", 2)[0] == 0
    base = json.loads(out.read_text())
    for edit, needle in (
        ({"thresholds": {**base["thresholds"], "greedy1": 1e308}}, "thresholds[greedy1]"),
        ({"thresholds": {**base["thresholds"], "greedy2": -2.0}}, "thresholds[greedy2]"),
        ({"gap_s": float("nan")}, "'gap_s'"),
        ({"margin": -1}, "'margin'"),
    ):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({**base, **edit}))
        rc, _, err = _run(capsys, "evaluate", a, "--border", 2, "--thresholds", bad, "--out", tmp_path / "x")
        assert rc == 2 and err.count("\n") == 1 and "bad.json" in err and needle in err, err
        assert not (tmp_path / "x").exists()
        rc, _, err = _run(capsys, "detect", a / "a_target" / "frames", "--thresholds", bad, "--stats", tmp_path / "s.csv")
        assert rc == 2 and "bad.json" in err and needle in err, err
    far = tmp_path / "far.json"
    far.write_text(json.dumps({**base, "thresholds": {**base["thresholds"], "baseline": 1e308}}))
    rc, _, err = _run(capsys, "evaluate", a, "--border", 2, "--thresholds", far, "--out", tmp_path / "ev")
    assert rc == 0 and err == "", err
    assert (tmp_path / "ev" / "review.html").is_file()
