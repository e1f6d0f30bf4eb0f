"""``skysentry detect`` end to end on a generated FFV1 video, and its bad inputs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from skysentry.detect import DetectorConfig
from skysentry.detect.cli import DETECTION_COLUMNS, STATS_COLUMNS
from skysentry.detect.synthetic import make_sequence
from skysentry.video import write_video


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skysentry.cli", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    frames, truth = make_sequence((120, 160), 120, seed=2)
    path = d / "seq.avi"
    write_video(path, frames, fps=25)
    return path, truth


def test_end_to_end(tmp_path, video) -> None:
    path, truth = video
    out = tmp_path / "out"
    r = _cli(
        "detect", str(path),
        "--stats", str(out / "stats.csv"),
        "--detections", str(out / "det.csv"),
        "--plot", str(out / "plot.png"),
        "--save-config", str(out / "config.json"),
        "--threshold", "greedy1=0.3", "--threshold", "isd=0.99",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "frames: 120" in r.stdout and "greedy1: first declaration at frame" in r.stdout
    with open(out / "stats.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == STATS_COLUMNS and len(rows) == 121
    assert [int(x[0]) for x in rows[1:]] == list(range(1, 121))
    with open(out / "det.csv") as fh:
        dets = list(csv.DictReader(fh))
    assert tuple(dets[0].keys()) == DETECTION_COLUMNS
    g1 = [d for d in dets if d["rule"] == "greedy1"]
    k = int(g1[0]["frame"]) - 1
    assert truth[k]["present"]
    assert abs(int(g1[0]["row"]) - truth[k]["row"]) <= 1.5 and abs(int(g1[0]["col"]) - truth[k]["col"]) <= 1.5
    img = cv2.imread(str(out / "plot.png"))
    assert img is not None and img.shape[0] > 100
    cfg = DetectorConfig.load(out / "config.json")
    assert cfg.thresholds["greedy1"] == 0.3 and cfg.thresholds["isd"] == 0.99


def test_options_patch_file_mask_and_config(tmp_path, video) -> None:
    path, _ = video
    patch = tmp_path / "bank.json"
    patch.write_text(json.dumps([[[0, 0, 0.5], [-1, 0, 0.5]], {"offsets": [[0, 0], [0, 1], [0, -1]]}]))
    mask = np.zeros((120, 160), np.uint8)
    mask[:, 80:] = 255
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    DetectorConfig(profile="paper", polarity="both", se="disk:2").save(tmp_path / "cfg.json")
    r = _cli(
        "detect", str(path), "--config", str(tmp_path / "cfg.json"), "--patch", str(patch),
        "--mask", str(tmp_path / "mask.png"), "--p-enter", "0.05", "--p-exit", "0.02", "--scale", "0.5",
        "--stats", str(tmp_path / "s.csv"), "--save-config", str(tmp_path / "used.json"),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    used = DetectorConfig.load(tmp_path / "used.json")
    assert used.polarity == "both" and used.se == "disk:2" and used.p_enter == 0.05 and used.scale == 0.5
    assert len(used.patches()) == 2 and used.mask is not None and not used.mask[:, :80].any()
    assert used.p_stay == 0.5  # the default, saved with the configuration
    with open(tmp_path / "s.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert all(int(row["greedy1_col"]) >= 80 for row in rows[1:])  # no evidence outside the sky mask


@pytest.mark.parametrize(("text", "expected"), [("0.8", 0.8), ("equal", None)])
def test_p_stay_option(tmp_path, video, text, expected) -> None:
    path, _ = video
    r = _cli("detect", str(path), "--p-stay", text, "--save-config", str(tmp_path / "used.json"))
    assert r.returncode == 0, r.stderr
    assert DetectorConfig.load(tmp_path / "used.json").p_stay == expected


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["{missing}"], "no such file"),
        (["{garbage}"], "not a video"),
        (["{video}", "--polarity", "grey"], "polarity"),
        (["{video}", "--se", "rect:4"], "se"),
        (["{video}", "--patch", "diagonal"], "patch"),
        (["{video}", "--p-enter", "1.5"], "--p-enter"),
        (["{video}", "--p-exit", "abc"], "--p-exit"),
        (["{video}", "--p-stay", "often"], "--p-stay"),
        (["{video}", "--p-stay", "-0.1"], "--p-stay"),
        (["{video}", "--threshold", "greedy3=0.1"], "unknown rule"),
        (["{video}", "--threshold", "greedy1"], "RULE=H"),
        (["{video}", "--mask", "{missing}"], "--mask"),
        (["{video}", "--config", "{missing}"], "no such file"),
    ],
)
def test_bad_input_fails_cleanly(tmp_path, video, args, match) -> None:
    garbage = tmp_path / "garbage.mkv"
    garbage.write_bytes(b"\x00" * 1000)
    subs = {"video": str(video[0]), "missing": str(tmp_path / "missing.mkv"), "garbage": str(garbage)}
    out = tmp_path / "out"
    r = _cli(
        "detect",
        *[a.format(**subs) for a in args],
        "--stats",
        str(out / "s.csv"),
        "--plot",
        str(out / "p.png"),
    )
    assert r.returncode != 0
    err = [line for line in r.stderr.splitlines() if line.startswith("skysentry: error:")]
    assert len(err) == 1 and match in err[0], r.stderr
    assert not out.exists() or list(out.iterdir()) == []


def test_truncated_video_leaves_no_output(tmp_path, video) -> None:
    data = video[0].read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    r = _cli("detect", str(cut), "--stats", str(tmp_path / "s.csv"), "--detections", str(tmp_path / "d.csv"))
    assert r.returncode == 2 and "truncated" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.avi"]


def test_sky_ground_prior_from_meta_json_beside_the_input(tmp_path) -> None:
    """``--sky-ground auto`` (default) reads the sensor of a ``meta.json`` beside INPUT: a bright
    textured band below the sky is a cloud bank for a visible camera (no mask) and ground without a
    prior (``--sky-ground any``, or a thermal camera)."""
    frames, _ = make_sequence((120, 160), 8, seed=6)
    rng = np.random.default_rng(6)
    bank = np.clip(220 + 20 * rng.standard_normal((40, 160)), 0, 255).astype(np.uint8)
    for f in frames:
        f[80:] = bank
    seq = tmp_path / "SEQ"
    seq.mkdir()
    src = seq / "video.mkv"
    write_video(src, frames, fps=10)
    (seq / "meta.json").write_text(json.dumps({"fps": 10, "sensor": "visible"}))
    auto = _cli("detect", str(src), "--no-progress")
    assert auto.returncode == 0, auto.stderr
    assert "sky mask" not in auto.stdout
    anyp = _cli("detect", str(src), "--no-progress", "--sky-ground", "any")
    assert anyp.returncode == 0, anyp.stderr
    assert "sky mask: automatic" in anyp.stdout
    paper = _cli("detect", str(src), "--no-progress", "--profile", "paper")  # the paper profile: no prior
    assert paper.returncode == 0, paper.stderr
    assert "sky mask: automatic" in paper.stdout
    (seq / "meta.json").write_text(json.dumps({"fps": 10, "sensor": "thermal infrared"}))
    thermal = _cli("detect", str(src), "--no-progress")
    assert thermal.returncode == 0, thermal.stderr
    assert "sky mask: automatic" in thermal.stdout
    (seq / "meta.json").write_text("{oops")
    bad = _cli("detect", str(src), "--no-progress")
    assert bad.returncode == 2
    assert bad.stderr.startswith("skysentry: error: ") and "meta.json" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_sky_auto_masks_ground_and_off_searches_everything(tmp_path) -> None:
    """``--sky auto`` (default) masks textured ground below a horizon; ``--sky off`` does not."""
    frames, _ = make_sequence((120, 160), 12, seed=5)
    rng = np.random.default_rng(5)
    ground = np.clip(70 + 30 * rng.standard_normal((40, 160)), 0, 255).astype(np.uint8)
    for f in frames:
        f[80:] = ground  # static textured ground: the structure that captures an unmasked filter
    src = tmp_path / "ground.mkv"
    write_video(src, frames, fps=10)
    auto = _cli("detect", str(src), "--no-progress", "--stats", str(tmp_path / "auto.csv"))
    assert auto.returncode == 0, auto.stderr
    assert "sky mask: automatic" in auto.stdout
    off = _cli("detect", str(src), "--no-progress", "--sky", "off", "--stats", str(tmp_path / "off.csv"))
    assert off.returncode == 0, off.stderr
    assert "sky mask" not in off.stdout
    # with the mask the Greedy-1 peak stays in the sky rows; unmasked it is captured by the ground
    import csv

    with open(tmp_path / "auto.csv") as fh:
        auto_rows = [int(r["greedy1_row"]) for r in csv.DictReader(fh)]
    assert max(auto_rows[-5:]) < 80


def test_a_configuration_without_thresholds_says_so(tmp_path, video) -> None:
    """The shipped thresholds hold only for the default real-video configuration: with another one
    (here the evidence scales) no rule can declare, and the summary says why instead of going quiet."""
    path, _ = video
    r = _cli("detect", str(path), "--scales", "1,2", "--stats", str(tmp_path / "s.csv"))
    assert r.returncode == 0, r.stderr
    assert "no thresholds: no rule declares" in r.stdout and "declaration" not in r.stdout.replace(
        "declares", ""
    )
    with open(tmp_path / "s.csv") as fh:
        assert len(list(csv.reader(fh))) == 121  # the statistics are still written
    # with a threshold given, the rule declares as usual and the note is not printed
    r = _cli("detect", str(path), "--scales", "1,2", "--threshold", "greedy1=0.3")
    assert r.returncode == 0, r.stderr
    assert "no thresholds" not in r.stdout and "greedy1:" in r.stdout


def test_polarity_from_meta_json(tmp_path) -> None:
    """Without ``--polarity`` (or ``--config``), ``detect`` takes the polarity of the sequence's
    ``meta.json`` (a white-hot thermal clip: bright), as ``evaluate`` does per sequence."""
    frames, _ = make_sequence((120, 160), 6, seed=8)
    seq = tmp_path / "SEQ"
    seq.mkdir()
    src = seq / "video.mkv"
    write_video(src, frames, fps=10)
    (seq / "meta.json").write_text(
        json.dumps({"fps": 10, "sensor": "thermal infrared", "polarity": "bright"})
    )
    r = _cli("detect", str(src), "--no-progress", "--save-config", str(tmp_path / "a.json"))
    assert r.returncode == 0, r.stderr
    assert "polarity: bright (meta.json)" in r.stdout
    assert DetectorConfig.load(tmp_path / "a.json").polarity == "bright"
    r = _cli(
        "detect", str(src), "--no-progress", "--polarity", "dark", "--save-config", str(tmp_path / "b.json")
    )
    assert r.returncode == 0, r.stderr
    assert "polarity:" not in r.stdout and DetectorConfig.load(tmp_path / "b.json").polarity == "dark"
    (seq / "meta.json").write_text(json.dumps({"fps": 10, "polarity": "white-hot"}))
    bad = _cli("detect", str(src), "--no-progress", "--stats", str(tmp_path / "s.csv"))
    assert bad.returncode == 2 and bad.stderr.startswith("skysentry: error: ") and "polarity" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "s.csv").exists()
    (seq / "meta.json").write_text(json.dumps({"fps": 10}))  # no polarity: the default, dark
    r = _cli("detect", str(src), "--no-progress", "--save-config", str(tmp_path / "c.json"))
    assert r.returncode == 0 and DetectorConfig.load(tmp_path / "c.json").polarity == "dark"
