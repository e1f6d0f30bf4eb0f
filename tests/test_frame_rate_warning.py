"""Thresholds files record the frame rates they were calibrated at; ``detect`` and ``evaluate --thresholds``
warn (stderr, one line, exit 0, outputs unchanged) when a source's rate is far from all of them — the
detector counts frames, so its false-alarm rate moves with the frame rate (docs/evaluation.md)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from skysentry.cli import main
from skysentry.detect.thresholds_file import (
    FRAME_RATE_TOLERANCE,
    load_shipped_thresholds,
    load_thresholds,
    shipped_thresholds_path,
)
from skysentry.errors import InputError
from test_calibrate_cli import write_seq  # the tiny on-disk sequences of the calibrate tests (10 fps)


def _run(capsys, *argv):
    rc = main([str(x) for x in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _with_fps(src: Path, dst: Path, fps: float) -> Path:
    shutil.copytree(src, dst)
    meta = json.loads((dst / "meta.json").read_text())
    (dst / "meta.json").write_text(json.dumps({**meta, "fps": fps}))
    return dst


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    root = tmp_path_factory.mktemp("fps")
    ds = root / "ten"
    write_seq(ds, "a_target", onset=8, seed=1)
    write_seq(ds, "b_clutter", onset=None, seed=2, blob=True)
    out = root / "th.json"
    assert main(["calibrate", str(ds), "--far", "0", "--out", str(out), "--border", "2"]) == 0
    return root, ds, out


def test_calibrate_records_the_frame_rates(calibrated):
    _, _, out = calibrated
    rec = json.loads(out.read_text())
    assert rec["frame_rates"] == [10.0]
    assert load_thresholds(out).frame_rates == (10.0,)


def test_the_shipped_file_records_its_frame_rate():
    th = load_shipped_thresholds()
    assert th is not None and th.frame_rates == (30.0,)


@pytest.mark.parametrize(
    ("fps", "warns"),
    [
        (30.0, False),
        (25.0, False),
        (40.0, False),
        (22.5, False),
        (20.0, True),
        (15.0, True),
        (60.0, True),
        (10.0, True),
    ],
)
def test_mismatch_is_a_ratio_beyond_the_tolerance(fps, warns):
    th = load_shipped_thresholds()
    assert th is not None
    msg = th.frame_rate_mismatch(fps)
    assert (msg is not None) == warns
    assert (30.0 / FRAME_RATE_TOLERANCE <= fps <= 30.0 * FRAME_RATE_TOLERANCE) != warns
    if warns:
        assert "30 fps" in msg and f"{fps:g} fps" in msg and "\n" not in msg


def test_unknown_rates_never_warn(tmp_path):
    th = load_shipped_thresholds()
    assert th is not None
    for fps in (None, 0.0, -5.0, float("nan"), float("inf")):
        assert th.frame_rate_mismatch(fps) is None
    rec = json.loads(shipped_thresholds_path().read_text())
    del rec["frame_rates"]  # a file from before session 11
    old = tmp_path / "old.json"
    old.write_text(json.dumps(rec))
    assert load_thresholds(old).frame_rates == () and load_thresholds(old).frame_rate_mismatch(5.0) is None


@pytest.mark.parametrize("bad", [[], "30", [30, "x"], [0.0], [-1.0], [True], None])
def test_bad_frame_rates_are_refused_naming_the_field(tmp_path, bad):
    rec = json.loads(shipped_thresholds_path().read_text())
    rec["frame_rates"] = bad
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(rec))
    if bad in ([], None):  # empty or absent: not recorded, accepted
        assert load_thresholds(p).frame_rates == ()
        return
    with pytest.raises(InputError, match="frame_rates"):
        load_thresholds(p)


def test_detect_warns_only_off_the_calibrated_rate(calibrated, tmp_path, capsys):
    root, ds, out = calibrated
    same = ds / "a_target"
    fast = _with_fps(same, tmp_path / "fast", 30.0)
    stats_a, stats_b = tmp_path / "a.csv", tmp_path / "b.csv"
    rc, _, err = _run(
        capsys, "detect", same / "frames", "--thresholds", out, "--no-progress", "--stats", stats_a
    )
    assert rc == 0 and "warning" not in err, err
    rc, _, err = _run(
        capsys, "detect", fast / "frames", "--thresholds", out, "--no-progress", "--stats", stats_b
    )
    assert rc == 0
    lines = [x for x in err.splitlines() if x]
    assert len(lines) == 1 and lines[0].startswith("skysentry: warning: th.json: ")
    assert "10 fps footage, this source is 30 fps" in lines[0]
    # a warning only: the same frames give the same statistics
    assert stats_a.read_text() == stats_b.read_text()


def test_evaluate_warns_once_per_rate(calibrated, tmp_path, capsys):
    root, ds, out = calibrated
    mixed = tmp_path / "mixed"
    shutil.copytree(ds, mixed)
    _with_fps(ds / "a_target", mixed / "c_fast", 30.0)
    _with_fps(ds / "b_clutter", mixed / "d_fast", 30.0)
    rc, text, err = _run(capsys, "evaluate", mixed, "--border", "2", "--thresholds", out)
    assert rc == 0 and "at fixed thresholds" in text
    warn = [x for x in err.splitlines() if "warning" in x]
    assert len(warn) == 1 and "this source is 30 fps" in warn[0] and warn[0].endswith("(2 sequences)")


def test_a_run_that_fails_keeps_its_one_error_line(calibrated, tmp_path, capsys):
    _, ds, out = calibrated
    fast = _with_fps(ds / "a_target", tmp_path / "fast", 30.0)
    import cv2
    import numpy as np

    cv2.imwrite(str(fast / "frames" / "000020.png"), np.zeros((10, 12), np.uint8))  # shape changes mid-stream
    stats = tmp_path / "s.csv"
    rc, _, err = _run(
        capsys, "detect", fast / "frames", "--thresholds", out, "--no-progress", "--sky", "off", "--stats", stats
    )
    lines = [x for x in err.splitlines() if x]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("skysentry: error:"), err
    assert not stats.exists()
