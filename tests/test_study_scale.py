"""benchmarks/study_scale.py: the re-sampled data sets behind docs/evaluation.md's robustness tables
(image scale, field of view, frame rate, sample format, noise, compression) keep frames, truth and meta
consistent with the original."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysentry.evaluate.dataset import load_dataset
from skysentry.video import read_frames

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("study_scale", ROOT / "benchmarks" / "study_scale.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _dataset(root: Path, n: int = 10) -> list[np.ndarray]:
    """One sequence of ``n`` distinct 24×32 frames; the target box moves 1 px a frame from frame 2."""
    seq = root / "SEQ"
    (seq / "frames").mkdir(parents=True)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (24, 32), dtype=np.uint8) for _ in range(n)]
    for k, f in enumerate(frames):
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), f)
    rows = ["frame,present,x,y,w,h,range_m"]
    rows += [f"{k},0,,,,," if k < 2 else f"{k},1,{4.0 + k:.2f},7.50,3.00,2.00,{900 - k}" for k in range(n)]
    (seq / "truth.csv").write_text("\n".join(rows) + "\n")
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
    (seq / "meta.json").write_text(json.dumps(meta))
    return frames


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_k_keeps_frames_truth_and_fps_in_step(tmp_path, study):
    frames = _dataset(tmp_path / "in")
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--every", "3"]) == 0
    out = tmp_path / "out" / "SEQ"
    got = list(read_frames(out / "video.mkv"))
    assert len(got) == 4  # frames 0, 3, 6, 9
    for g, k in zip(got, (0, 3, 6, 9), strict=True):
        np.testing.assert_array_equal(g, frames[k])  # FFV1: lossless
    rows = _rows(out / "truth.csv")
    assert [r["frame"] for r in rows] == ["0", "1", "2", "3"]
    assert [r["present"] for r in rows] == ["0", "1", "1", "1"]
    assert [float(r["x"]) for r in rows[1:]] == [7.0, 10.0, 13.0]  # the original frames 3, 6, 9
    assert [r["range_m"] for r in rows] == ["", "897", "894", "891"]
    meta = json.loads((out / "meta.json").read_text())
    assert meta["fps"] == 10.0 and "one frame in 3" in meta["note"]
    # and the result is a valid data set of the documented layout
    ds = load_dataset(tmp_path / "out")
    assert [s.name for s in ds.sequences] == ["SEQ"]


def test_factor_scales_boxes_about_pixel_centres(tmp_path, study):
    _dataset(tmp_path / "in", n=4)
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--factor", "0.5"]) == 0
    out = tmp_path / "out" / "SEQ"
    got = list(read_frames(out / "video.mkv"))
    assert len(got) == 4 and got[0].shape == (12, 16)
    rows = _rows(out / "truth.csv")
    x3, w3 = float(rows[3]["x"]), float(rows[3]["w"])
    assert x3 == pytest.approx((7.0 + 0.5) * 0.5 - 0.5, abs=0.005) and w3 == pytest.approx(1.5)
    assert json.loads((out / "meta.json").read_text())["fps"] == 30.0


def test_zoom_enlarges_and_crops_about_the_median_centre(tmp_path, study):
    """``--zoom 2``: each frame enlarged twice (bilinear) and cropped back to 24×32 about the median
    truth centre (x = 6 … 13, median 9.5; y = 7.5), the truth moved with the crop."""
    frames = _dataset(tmp_path / "in", n=10)
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--zoom", "2"]) == 0
    out = tmp_path / "out" / "SEQ"
    got = list(read_frames(out / "video.mkv"))
    assert len(got) == 10 and got[0].shape == (24, 32)
    # the crop's corner: centre (9.5 + ½)·2 − ½ = 19.5 → column round(19.5 − 16) = 4, row
    # (7.5 + ½)·2 − ½ = 15.5 → round(15.5 − 12) = 4
    big = cv2.resize(frames[5], None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR)
    np.testing.assert_array_equal(got[5], big[4:28, 4:36])
    rows = _rows(out / "truth.csv")
    assert [r["present"] for r in rows[:2]] == ["0", "0"]
    for k in range(2, 10):
        x_big = (4.0 + k + 0.5) * 2 - 0.5
        assert float(rows[k]["x"]) == pytest.approx(x_big - 4, abs=0.005)
        assert float(rows[k]["y"]) == pytest.approx((7.5 + 0.5) * 2 - 0.5 - 4, abs=0.005)
        assert float(rows[k]["w"]) == pytest.approx(6.0) and float(rows[k]["h"]) == pytest.approx(4.0)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["fps"] == 30.0 and "enlarged x2.0 and cropped to 32x24 at (4, 4)" in meta["note"]
    assert [s.name for s in load_dataset(tmp_path / "out").sequences] == ["SEQ"]


def test_zoom_writes_a_centre_outside_the_crop_absent(tmp_path, study):
    """A target that runs across the frame: at four times, the crop about its median centre loses
    the first and last positions, which are written ``present = 0`` with blank cells."""
    seq = tmp_path / "in" / "SEQ"
    (seq / "frames").mkdir(parents=True)
    for k in range(5):
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), np.full((24, 32), 40 * k, np.uint8))
    rows = ["frame,present,x,y,w,h,range_m"] + [f"{k},1,{1.0 + 7.0 * k:.2f},12.00,2,2," for k in range(5)]
    (seq / "truth.csv").write_text("\n".join(rows) + "\n")
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
    (seq / "meta.json").write_text(json.dumps(meta))
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--zoom", "4"]) == 0
    got = _rows(tmp_path / "out" / "SEQ" / "truth.csv")
    assert [r["present"] for r in got] == ["0", "0", "1", "0", "0"]
    assert got[0]["x"] == got[0]["y"] == got[0]["w"] == got[0]["h"] == ""
    assert 0 <= float(got[2]["x"]) < 32


def test_word16_writes_16_bit_samples(tmp_path, study):
    """``--word16 64,4000``: 16-bit PNG frames holding 64·v + 4000, read back as uint16 by the
    project's reader; truth unchanged; a valid data set."""
    frames = _dataset(tmp_path / "in", n=3)
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--word16", "64,4000"]) == 0
    out = tmp_path / "out" / "SEQ"
    assert not (out / "video.mkv").exists() and not (out / ".frames.partial").exists()
    got = list(read_frames(out / "frames"))
    assert len(got) == 3
    for g, f in zip(got, frames, strict=True):
        assert g.dtype == np.uint16
        np.testing.assert_array_equal(g, f.astype(np.uint16) * 64 + 4000)
    assert _rows(out / "truth.csv") == _rows(tmp_path / "in" / "SEQ" / "truth.csv")
    assert "16-bit samples 64*v+4000" in json.loads((out / "meta.json").read_text())["note"]
    assert [s.name for s in load_dataset(tmp_path / "out").sequences] == ["SEQ"]


def test_noise_is_gaussian_of_the_given_sigma_and_seeded(tmp_path, study):
    """``--noise 3``: each frame differs from the original by rounded N(0, 3²) draws (mid-grey frames,
    so nothing is clipped); the same seed repeats the study exactly, another seed does not; truth
    unchanged."""
    seq = tmp_path / "in" / "SEQ"
    (seq / "frames").mkdir(parents=True)
    rng = np.random.default_rng(1)
    frames = [rng.integers(100, 156, (64, 80), dtype=np.uint8) for _ in range(4)]
    for k, f in enumerate(frames):
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), f)
    (seq / "truth.csv").write_text(
        "frame,present,x,y,w,h,range_m\n" + "".join(f"{k},1,9,9,2,2,\n" for k in range(4))
    )
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
    (seq / "meta.json").write_text(json.dumps(meta))
    outs = {}
    for name, extra in (("a", []), ("b", []), ("c", ["--seed", "7"])):
        assert study.main([str(tmp_path / "in"), str(tmp_path / name), "--noise", "3", *extra]) == 0
        outs[name] = list(read_frames(tmp_path / name / "SEQ" / "video.mkv"))
    d = np.stack([g.astype(float) - f for g, f in zip(outs["a"], frames, strict=True)])
    assert abs(d.mean()) < 0.1 and d.std() == pytest.approx(np.sqrt(9 + 1 / 12), rel=0.05)
    assert np.all(d == np.rint(d)) and np.abs(d).max() < 6 * 3
    for g, h in zip(outs["a"], outs["b"], strict=True):
        np.testing.assert_array_equal(g, h)
    assert any(not np.array_equal(g, h) for g, h in zip(outs["a"], outs["c"], strict=True))
    got = _rows(tmp_path / "a" / "SEQ" / "truth.csv")
    assert [(float(r["x"]), float(r["w"]), r["present"]) for r in got] == [(9.0, 2.0, "1")] * 4
    assert (
        "Gaussian noise sigma 3 (seed 0)"
        in json.loads((tmp_path / "a" / "SEQ" / "meta.json").read_text())["note"]
    )


def test_jpeg_passes_every_frame_through_the_codec(tmp_path, study):
    """``--jpeg 30``: every written frame is OpenCV's JPEG decode of the JPEG encode of the original
    at quality 30 (stored losslessly after it), not the original."""
    frames = _dataset(tmp_path / "in", n=3)
    assert study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--jpeg", "30"]) == 0
    got = list(read_frames(tmp_path / "out" / "SEQ" / "video.mkv"))
    for g, f in zip(got, frames, strict=True):
        ok, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 30])
        assert ok
        np.testing.assert_array_equal(g, cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE))
        assert not np.array_equal(g, f)
    assert "JPEG quality 30" in json.loads((tmp_path / "out" / "SEQ" / "meta.json").read_text())["note"]


def _blob_dataset(root: Path, n: int = 6) -> list[np.ndarray]:
    """One sequence of ``n`` 48×64 frames: a smooth sky gradient, a dark 3×3 target moving 2 px a
    frame from frame 1 (truth box 3×3 at its centre), and a dark clutter blob that never moves."""
    seq = root / "SEQ"
    (seq / "frames").mkdir(parents=True)
    yy, xx = np.mgrid[0:48, 0:64]
    sky = (120 + 0.5 * yy + 0.2 * xx).astype(np.uint8)
    frames, rows = [], ["frame,present,x,y,w,h,range_m"]
    for k in range(n):
        f = sky.copy()
        f[30:33, 50:53] = 40  # clutter, never in the truth
        if k >= 1:
            cx = 10 + 2 * k
            f[19:22, cx - 1 : cx + 2] = 30
            rows.append(f"{k},1,{cx},20,3,3,")
        else:
            rows.append(f"{k},0,,,,,")
        frames.append(f)
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), f)
    (seq / "truth.csv").write_text("\n".join(rows) + "\n")
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
    (seq / "meta.json").write_text(json.dumps(meta))
    return frames


@pytest.mark.parametrize("every", [1, 2])
def test_remove_target_paints_out_the_truth_box_only(tmp_path, study, every):
    """``--remove-target 2``: in every frame with the target, its box grown by 2 px is filled from
    the sky around it (no pixel there darker than the sky's own range, the dark target gone); every
    pixel outside the grown box, the clutter blob included, is as recorded; frames without the target
    are unchanged; the truth is written as it was (renumbered with ``--every``)."""
    frames = _blob_dataset(tmp_path / "in")
    args = [str(tmp_path / "in"), str(tmp_path / "out"), "--remove-target", "2", "--every", str(every)]
    assert study.main(args) == 0
    out = tmp_path / "out" / "SEQ"
    got = list(read_frames(out / "video.mkv"))
    kept = list(range(0, len(frames), every))
    assert len(got) == len(kept)
    rows = _rows(out / "truth.csv")
    for g, k, r in zip(got, kept, rows, strict=True):
        f = frames[k]
        assert r["present"] == ("1" if k >= 1 else "0")
        if k == 0:
            np.testing.assert_array_equal(g, f)
            continue
        cx = 10 + 2 * k
        assert float(r["x"]) == cx and float(r["w"]) == 3.0
        box = np.zeros(f.shape, bool)
        box[19 - 2 : 22 + 2, cx - 1 - 2 : cx + 2 + 2] = True
        np.testing.assert_array_equal(g[~box], f[~box])  # the clutter blob stays, all else too
        assert g[box].min() >= 120 and g[box].max() <= 160  # the sky's range: the target is gone
    assert "target painted out" in json.loads((out / "meta.json").read_text())["note"]


def test_noise_refuses_16_bit_frames(tmp_path, study, capsys):
    """A 16-bit source would be clipped to 0…255 by the noise step: refused with one error line
    naming the sequence, exit 2, before anything of the sequence is written."""
    seq = tmp_path / "in" / "SEQ"
    (seq / "frames").mkdir(parents=True)
    for k in range(2):
        cv2.imwrite(str(seq / "frames" / f"{k:06d}.png"), np.full((16, 16), 4000 + k, np.uint16))
    (seq / "truth.csv").write_text("frame,present,x,y,w,h,range_m\n0,0,,,,,\n1,0,,,,,\n")
    meta = {"fps": 30.0, "polarity": "dark", "sensor": "test", "source": "test", "licence": "CC0-1.0"}
    (seq / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(SystemExit) as e:
        study.main([str(tmp_path / "in"), str(tmp_path / "out"), "--noise", "2"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["study_scale: error: SEQ: --noise and --jpeg take 8-bit frames, got uint16"]
    assert not (tmp_path / "out" / "SEQ").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["--noise", "-1"],
        ["--noise", "nan"],
        ["--noise", "100"],
        ["--jpeg", "0"],
        ["--jpeg", "101"],
        ["--seed", "-3"],
        ["--every", "0"],
        ["--factor", "0.01"],
        ["--zoom", "0.5"],
        ["--zoom", "2", "--factor", "2"],
        ["--word16", "64"],
        ["--word16", "300,0"],
        ["--word16", "0,10"],
        ["--remove-target", "-1"],
        ["--remove-target", "65"],
        ["--remove-target", "abc"],
    ],
)
def test_bad_options_are_refused(tmp_path, study, args, capsys):
    _dataset(tmp_path / "in", n=2)
    with pytest.raises(SystemExit) as e:
        study.main([str(tmp_path / "in"), str(tmp_path / "out"), *args])
    assert e.value.code == 2
    assert not (tmp_path / "out").exists()
