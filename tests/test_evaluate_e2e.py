"""The evaluator end to end with the real detector, on tiny data sets written to disk."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysentry.cli import main
from skysentry.detect import Detector, DetectorConfig
from skysentry.errors import InputError, InvalidValueError
from skysentry.evaluate import EvaluateConfig, evaluate_dataset, read_statistics
from skysentry.scenes import (
    CameraConfig,
    CloudConfig,
    GroundConfig,
    SceneConfig,
    SequenceConfig,
    render_sequence,
)

META = {"fps": 10.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
H, W, N = 40, 56, 24


def write_seq(
    root: Path, name: str, *, onset: int | None, seed: int, blob: bool = False
) -> tuple[Path, list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    seq = root / name
    (seq / "frames").mkdir(parents=True)
    rows = ["frame,present,x,y,w,h,range_m"]
    frames = []
    for k in range(N):
        img = 180 + rng.normal(0, 1.0, (H, W))
        if blob:
            img[8:11, 40:43] -= 14  # static 3x3 dark cloud feature
        if onset is not None and k >= onset:
            r, c = 24 - (k - onset) // 8, 20
            img[r, c] -= 25
            rows.append(f"{k},1,{c},{r},1,1,{3000 - 85 * (k - onset)}")
        else:
            rows.append(f"{k},0,,,,,")
        f = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        frames.append(f)
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), f)
    (seq / "truth.csv").write_text("\n".join(rows) + "\n")
    (seq / "meta.json").write_text(json.dumps(META))
    return seq, frames


@pytest.fixture
def dataset(tmp_path):
    root = tmp_path / "ds"
    _, fa = write_seq(root, "a_target", onset=8, seed=1)
    _, fb = write_seq(root, "b_clutter", onset=None, seed=2, blob=True)
    return root, {"a_target": fa, "b_clutter": fb}


def _inner(b):
    m = np.zeros((H, W), bool)
    m[b:-b, b:-b] = True
    return m


@pytest.mark.parametrize("profile", ["paper", "real"])
@pytest.mark.parametrize(("border", "evidence_border"), [(2, 2), (4, 2)])
def test_statistics_match_a_direct_detector_run_and_cv2(dataset, tmp_path, border, evidence_border, profile):
    root, frames = dataset
    out = tmp_path / "out"
    cfg = EvaluateConfig(border=border, evidence_border=evidence_border, detector={"profile": profile})
    ev = evaluate_dataset(root, cfg, out_dir=out)
    b = border
    for name, fr in frames.items():
        tab = read_statistics(out / "stats" / f"{name}.csv")
        # evidence from evidence_border px in, rule maxima from border px in
        search = None if border == evidence_border else _inner(border)
        det = Detector(
            (H, W),
            DetectorConfig(
                profile=profile, polarity="dark", mask=_inner(evidence_border), search_mask=search
            ),
        )
        se = cv2.getStructuringElement(cv2.MORPH_RECT, (5, 5))
        for k, f in enumerate(fr):
            r = det.step(f)
            assert (
                tab["greedy1"][k] == r.greedy1
                and (tab["greedy1_row"][k], tab["greedy1_col"][k]) == r.greedy1_peak
            )
            assert tab["greedy2"][k] == r.greedy2 and tab["isd_log10"][k] == r.isd_log10
            bh = cv2.morphologyEx(f, cv2.MORPH_CLOSE, se, borderType=cv2.BORDER_REPLICATE).astype(float) - f
            if profile == "real":  # the noise gate's state, as the detector reports it
                assert tab["noise_sigma"][k] == pytest.approx(r.noise_sigma, rel=1e-15)
                assert tab["coarse"][k] == float(r.coarse)
            else:
                assert np.isnan(tab["noise_sigma"][k]) and np.isnan(tab["coarse"][k])
            if profile == "real":  # the single-frame baseline on the evidence the filter sees
                assert tab["baseline"][k] == r.evidence_max
                assert (tab["baseline_row"][k], tab["baseline_col"][k]) == r.evidence_peak
                continue
            assert tab["baseline"][k] == pytest.approx(bh[b:-b, b:-b].max())
            if search is not None:
                assert min(r.greedy1_peak) >= b and min(r.greedy2_peak) >= b
    assert ev.masks == {"a_target": "none", "b_clutter": "none"}
    for f in (
        "summary.csv",
        "summary.md",
        "per_sequence.csv",
        "per_sequence.md",
        "config.json",
        "fig6.png",
        "fig5_a_target.png",
    ):
        assert (out / f).is_file(), f
    # one target sequence: its range has no standard error — an empty cell, never "nan"
    for f in ("summary.csv", "per_sequence.csv", "curve.csv"):
        assert "nan" not in (out / f).read_text().lower(), f
    saved = json.loads((out / "config.json").read_text())
    assert saved["evaluate"]["border"] == border and saved["evaluate"]["evidence_border"] == evidence_border


def test_zfa_scoring_of_the_run(dataset):
    root, _ = dataset
    ev = evaluate_dataset(root, EvaluateConfig(border=2))
    for (rule, view), res in ev.results.items():
        s = {x.sequence: x for x in res.sequences}
        assert not s["b_clutter"].has_target and not s["b_clutter"].detected
        if s["a_target"].detected:
            assert (
                s["a_target"].frame >= 8 and s["a_target"].range_m == 3000 - 85 * s["a_target"].latency_frames
            )
        # at the threshold no false alarm may remain: every incorrect frame's statistic is below it
        tr = ev.tracks["b_clutter"][rule]
        assert np.all(tr.stat[np.isfinite(tr.stat)] < res.threshold), (rule, view)
    # a 25-level one-pixel target on 1-level noise: the HMM's Greedy rule 1 must find it at zero false alarms
    assert ev.results[("greedy1", "paper")].detection_rate == 1.0


def test_unreadable_frame_and_keep_going(dataset, tmp_path, capsys):
    root, _ = dataset
    bad = root / "b_clutter" / "frames" / "000005.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(InputError, match="000005.png"):
        evaluate_dataset(root, EvaluateConfig())
    ev = evaluate_dataset(root, EvaluateConfig(keep_going=True))
    assert list(ev.truths) == ["a_target"] and "000005.png" in ev.errors["b_clutter"]
    out = tmp_path / "o"
    assert (
        main(["evaluate", str(root), "--keep-going", "--out", str(out), "--rules", "greedy1,baseline"]) == 1
    )
    assert "000005.png" in (out / "errors.txt").read_text()
    assert "b_clutter" in capsys.readouterr().out


def test_masks_auto_file_and_user(tmp_path):
    root = tmp_path / "ds"
    sc = SceneConfig(
        camera=CameraConfig(width=96, height=72, focal_px=300.0),
        clouds=CloudConfig(coverage=0.0),
        ground=GroundConfig(horizon_row=50.0, tree_height_px=3.0),
    )
    render_sequence(SequenceConfig(scene=sc, n_frames=6, encounter=None), root / "ground")
    render_sequence(
        SequenceConfig(
            scene=SceneConfig(camera=sc.camera, clouds=CloudConfig(coverage=0.0)), n_frames=6, encounter=None
        ),
        root / "sky",
    )
    ev = evaluate_dataset(root, EvaluateConfig(rules=("greedy1", "baseline")))
    assert ev.masks == {"ground": "auto", "sky": "none"}
    # the baseline never peaks on the ground when the sky mask is used
    assert np.all(ev.tracks["ground"]["baseline"].row < 50)
    m = np.zeros((72, 96), np.uint8)
    m[5:30, 5:90] = 255
    cv2.imwrite(str(root / "sky" / "mask.png"), m)
    ev = evaluate_dataset(root, EvaluateConfig(rules=("baseline",)))
    assert ev.masks["sky"] == "file" and np.all(ev.tracks["sky"]["baseline"].row < 30)
    user = tmp_path / "m.png"
    cv2.imwrite(str(user), np.zeros((10, 10), np.uint8))
    with pytest.raises(InputError, match="mask is 10x10"):
        evaluate_dataset(root, EvaluateConfig(mask=str(user)))


def test_bad_config():
    with pytest.raises(InvalidValueError, match="margin"):
        EvaluateConfig(margin=-1)
    with pytest.raises(InvalidValueError, match="sky"):
        EvaluateConfig(sky="maybe")
    with pytest.raises(InvalidValueError, match="border"):
        EvaluateConfig(border=-2)
    with pytest.raises(InvalidValueError, match="evidence_border .5. must not exceed border .4."):
        EvaluateConfig(evidence_border=5)
    with pytest.raises(InvalidValueError, match="polarity"):
        EvaluateConfig(polarity="grey")


def test_cli_detector_options(dataset, tmp_path, capsys):
    root, _ = dataset
    out = tmp_path / "cli"
    rc = main(
        [
            "evaluate",
            str(root),
            "--out",
            str(out),
            "--se",
            "rect:3",
            "--p-enter",
            "0.02",
            "--p-stay",
            "0.8",
            "--border",
            "3",
            "--rules",
            "greedy1",
        ]
    )
    assert rc == 0 and "Greedy 1" in capsys.readouterr().out
    saved = json.loads((out / "config.json").read_text())["evaluate"]
    assert saved["detector"] == {"se": "rect:3", "p_enter": 0.02, "p_stay": 0.8} and saved["border"] == 3
    assert main(["evaluate", str(root), "--se", "hex:3"]) == 2
    assert "se" in capsys.readouterr().err
    assert main(["evaluate", str(root), "--p-stay", "1.5"]) == 2
    assert "--p-stay" in capsys.readouterr().err
    assert main(["evaluate", str(root), "--p-stay", "often"]) == 2
    assert "--p-stay" in capsys.readouterr().err


def test_the_noise_gate_is_reported_per_sequence(tmp_path, capsys):
    """A sequence with σ = 4 grey levels of noise opens the gate in every frame and one with σ = 1
    in none: the summary (stdout and summary.md) says so, config.json keeps the per-sequence
    estimates, and the stats tables hold them per frame."""
    root = tmp_path / "ds"
    write_seq(root, "quiet", onset=8, seed=1)
    seq = root / "noisy"
    (seq / "frames").mkdir(parents=True)
    rng = np.random.default_rng(5)
    for k in range(N):
        f = np.clip(np.rint(150 + rng.normal(0, 4.0, (H, W))), 0, 255).astype(np.uint8)
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), f)
    (seq / "truth.csv").write_text("frame,present,x,y,w,h,range_m\n" + "".join(f"{k},0,,,,,\n" for k in range(N)))
    (seq / "meta.json").write_text(json.dumps(META))
    out = tmp_path / "out"
    assert main(["evaluate", str(root), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    line = next(ln for ln in printed.splitlines() if ln.startswith("noise gate: "))
    assert line.startswith("noise gate: coarse evidence scales in 1 of 2 sequences; ")
    assert line.endswith("(noisy 100 % of their frames)")
    assert line in (out / "summary.md").read_text()
    import html

    assert f"<p>{html.escape(line)}</p>" in (out / "review.html").read_text()
    noise = json.loads((out / "config.json").read_text())["noise"]
    assert noise["noisy"]["coarse_fraction"] == 1.0 and noise["quiet"]["coarse_fraction"] == 0.0
    assert noise["noisy"]["sigma_median"] == pytest.approx(4.0, rel=0.2)
    assert noise["quiet"]["sigma_median"] == pytest.approx(1.0, rel=0.35)
    tab = read_statistics(out / "stats" / "noisy.csv")
    assert (tab["coarse"] == 1.0).all() and np.isfinite(tab["noise_sigma"]).all()
    # with the gate off: no line, no estimates
    off = tmp_path / "off"
    assert main(["evaluate", str(root), "--out", str(off), "--noise-gate", "off"]) == 0
    assert "noise gate: " not in capsys.readouterr().out
    assert "noise" not in json.loads((off / "config.json").read_text())
    assert np.isnan(read_statistics(off / "stats" / "noisy.csv")["noise_sigma"]).all()


def test_a_statistics_table_from_before_the_noise_gate_still_reads(tmp_path):
    """The header without ``noise_sigma,coarse`` (tables written before session 19) reads, the two
    columns NaN; any other header is refused, naming the file."""
    from skysentry.evaluate.tables import STAT_COLUMNS

    legacy = [c for c in STAT_COLUMNS if c not in ("noise_sigma", "coarse")]
    p = tmp_path / "old.csv"
    p.write_text(",".join(legacy) + "\n" + ",".join(["1"] * len(legacy)) + "\n")
    tab = read_statistics(p)
    assert tab["greedy1"].tolist() == [1.0] and np.isnan(tab["noise_sigma"]).all() and np.isnan(tab["coarse"]).all()
    p.write_text(",".join(legacy[:-1]) + "\n")
    with pytest.raises(InputError, match="old.csv: line 1: expected header"):
        read_statistics(p)
