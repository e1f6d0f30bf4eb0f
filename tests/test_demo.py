"""``skysentry demo`` end to end (issue 6, item 2): files, headline numbers, and the report in Chromium."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from _browser import Browser, inspect_page
from skysentry.cli import main
from skysentry.sim import EncounterConfig
from skysentry.sim.vision import FRAME_COLUMNS, VisionConfig

ARGS = ["--size", "384x288", "--t-before", "30", "--seed", "2"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("demo")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--out", str(out), *ARGS])
    assert rc == 0
    return out, buf.getvalue()


def test_demo_writes_everything_and_prints_the_headline(demo: tuple[Path, str]) -> None:
    out, stdout = demo
    for name in ("report.html", "camera.webm", "stats.csv", "timeline.csv", "config.json", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    # stdout names the report and gives the numbers the issue asks a reader to find
    assert f"report: {out / 'report.html'}" in stdout
    assert f"range at first detection: {s['range_at_detection_m']:.0f} m" in stdout
    assert f"decision: C at t = {s['decision_time_s']:.2f} s" in stdout
    assert f"miss distance: {s['miss_distance_m']:.0f} m" in stdout and "NMAC cleared" in stdout
    assert s["decision"] == "C" and not s["nmac"] and s["nmac_no_avoid"]
    assert s["range_at_detection_m"] > s["range_at_decision_m"] > 0
    # stats.csv: one row per camera frame, the documented columns, times as in the simulator's log
    with (out / "stats.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(FRAME_COLUMNS)
    assert len(rows) == s["frames"]
    t = np.array([float(r["t"]) for r in rows])
    assert np.allclose(np.diff(t), 0.07, atol=1e-6)
    first = next(r for r in rows if r["on_target"] == "1")
    assert float(first["t"]) == pytest.approx(s["first_detection_time_s"], abs=1e-4)
    assert float(first["range_m"]) == pytest.approx(s["range_at_detection_m"], rel=1e-4)
    # the range printed is the distance between the recorded positions at that time
    assert 1000.0 < s["range_at_detection_m"] < 3500.0
    # config.json reproduces the configurations
    cfg = json.loads((out / "config.json").read_text())
    vis = VisionConfig.from_dict(cfg["vision"])
    assert (vis.width, vis.height) == (384, 288)
    enc = EncounterConfig.from_dict(cfg["encounter"])
    assert enc.t_before == 30.0 and enc.seed == 2 and enc.camera.focal_px == 600.0
    assert cfg["demo"]["seed"] == 2


def test_demo_report_in_chromium(browser: Browser, demo: tuple[Path, str]) -> None:
    out, _ = demo
    info = inspect_page(browser, out / "report.html")
    assert info["problems"] == []
    assert info["n_scripts"] == 0
    # views, two camera frames, statistics, image parameters
    assert info["n_figures"] == 5
    assert len(info["images"]) == 5
    for img in info["images"]:
        assert img["complete"] and img["w"] > 300 and img["h"] > 200, img
    assert len(info["videos"]) == 1
    v = info["videos"][0]
    assert v["error"] is None and v["ready"] >= 1 and (v["w"], v["h"]) == (384, 288), v
    html = (out / "report.html").read_text()
    s = json.loads((out / "summary.json").read_text())
    assert f"{s['range_at_detection_m']:.0f}" in html and "range at first detection" in html


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--clouds", "1.5"], "clouds"),
        (["--intruder-size", "-2"], "intruder-size"),
        (["--focal-px", "nan"], "focal-px"),
        (["--seed", "-1"], "seed"),
        (["--frame-dt", "0"], "frame-dt"),
    ],
)
def test_demo_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    out = tmp_path / "o"
    assert main(["demo", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error:") and needle in err[0]
    assert not (out / "report.html").exists()


def test_demo_bad_size_is_an_argparse_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--size", "640by480"]) == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err
