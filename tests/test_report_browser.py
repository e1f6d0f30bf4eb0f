"""The HTML report opened in a real headless Chromium, driven over the DevTools protocol.

The harness (``tests/_browser.py``, fixture ``browser`` in ``conftest.py``) starts Debian's ``chromium`` itself (``--remote-debugging-port=0``; the port is read from the
"DevTools listening on ws://..." line on stderr), opens the report from a ``file://`` URL and checks:
no console errors, no uncaught exceptions, no request for anything that is not inside the file (no
network, no side files), every ``<img>`` decoded (``naturalWidth > 0``), and the embedded video's
metadata loads. Chromium missing is a failure, not a skip: the project's bootstrap installs it.
The checker is itself tested on pages that must fail it (a console error, a broken image, an
external request).
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import numpy as np

from _browser import Browser, inspect_page
from skysentry.report import (
    EncounterRecord,
    FrameSnapshot,
    OverlayVideoWriter,
    Report,
    plot_detection_statistics,
    write_encounter_report,
)


def _demo_like_report(out: Path) -> tuple[Path, int]:
    """The closed-loop encounter report with every kind of content the demo puts in it."""
    rng = np.random.default_rng(0)
    n = 120
    t = np.arange(n) * 0.07
    own0 = np.c_[20.0 * t, np.zeros(n), np.full(n, -100.0)]
    intruder = np.c_[400.0 - 40.0 * t, np.full(n, 2.0), np.full(n, -100.0)]
    own = own0.copy()
    own[60:, 1] = 6.0 * (t[60:] - t[60]) ** 2
    frame = rng.normal(160.0, 2.0, (120, 160)).astype(np.float32)
    frame[60:63, 80:84] -= 35.0
    stats = {
        "greedy1": np.linspace(0, 1, n),
        "greedy2": np.linspace(0, 0.4, n),
        "isd_log10": np.linspace(0, 30, n),
    }
    size = 2.0 / (10.0 - t)
    video = out / "camera.webm"
    with OverlayVideoWriter(video, fps=14.3, scale=2) as vw:
        for k in range(20):
            vw.write(
                frame, box=(81.5, 61.0, 4.0, 3.0), crosshair=(81.0, 61.0), text=[f"t = {k * 0.07:.2f} s"]
            )
    record = EncounterRecord(
        t=t,
        own=own,
        intruder=intruder,
        own_no_avoid=own0,
        intruder_no_avoid=intruder,
        detection_t=t,
        statistics=stats,
        thresholds={"greedy1": 0.6},
        declarations={"greedy1": 2.0},
        params_t=t,
        params={"x": 0.1 * t, "y": 0 * t, "sx": 10 * size, "sy": 5 * size},
        rates_t=t,
        rates={"x": np.full(n, 0.1), "sx": 20.0 / (10.0 - t) ** 2},
        limits={"x": 0.5, "sx": np.linspace(0.2, 0.5, n)},
        decision="C",
        decision_time=4.2,
        first_detection_time=2.0,
        first_detection_rule="greedy1",
        snapshots=[
            FrameSnapshot("first declaration", 2.0, frame, 61, 81, (81.5, 61.0, 4.0, 3.0)),
            FrameSnapshot("decision", 4.2, frame, 61, 81, (81.5, 61.0, 4.0, 3.0)),
        ],
        video=video,
        config={"perception": "vision", "fps": 14.3},
        notes="Synthetic record for the browser test.",
    )
    path = write_encounter_report(record, out / "report.html", title="skysentry closed-loop demo (test)")
    # a plain Report with a linked (not embedded) lossless video and a table, too
    lossless = out / "camera.mkv"
    with OverlayVideoWriter(lossless, fps=14.3) as vw:
        vw.write(frame, box=(81.5, 61.0, 4.0, 3.0))
    extra = Report("extra").table({"rule": ["greedy1", "isd"], "h": [0.6, 12.0]}).video(lossless, "linked")
    extra.text("**bold** `code`").write(out / "extra.html")
    return path, 5


def test_report_loads_in_chromium_with_figures(browser: Browser, tmp_path: Path) -> None:
    path, n_fig = _demo_like_report(tmp_path)
    os.remove(tmp_path / "camera.webm")  # embedded: the report must not need the side file
    info = inspect_page(browser, path)
    assert info["problems"] == []
    assert info["title"] == "skysentry closed-loop demo (test)"
    assert info["n_scripts"] == 0
    assert info["n_figures"] == n_fig
    assert len(info["images"]) == n_fig
    for img in info["images"]:
        assert img["complete"] and img["w"] > 100 and img["h"] > 100, img
    assert len(info["videos"]) == 1
    v = info["videos"][0]
    assert v["error"] is None and v["ready"] >= 1 and (v["w"], v["h"]) == (320, 240), v
    extra = inspect_page(browser, tmp_path / "extra.html")
    assert extra["problems"] == [] and extra["images"] == [] and extra["videos"] == []


def test_checker_catches_console_error_broken_image_and_external_request(
    browser: Browser, tmp_path: Path
) -> None:
    """The browser checks above must be able to fail."""
    bad = tmp_path / "bad.html"
    good_png = Report("x").figure(plot_detection_statistics([0.0, 1.0], {"s": [0.0, 1.0]})).html()
    uri = re.search(r'src="(data:image/png;base64,[^"]+)"', good_png)
    assert uri is not None
    # (a truncated PNG still shows its decoded part in Chromium, so corrupt it instead)
    truncated = "data:image/png;base64," + base64.b64encode(b"\x89PNG\r\n\x1a\n not an image").decode()
    bad.write_text(
        "<!DOCTYPE html><html><head><title>bad</title><link rel='icon' href='data:,'></head><body>"
        f"<img src='{uri.group(1)}'><img src='{truncated}'>"
        "<img src='missing-side-file.png'>"
        "<script>console.error('boom')</script></body></html>",
        encoding="utf-8",
    )
    info = inspect_page(browser, bad)
    widths = [img["w"] for img in info["images"]]
    assert widths[0] > 0 and widths[1] == 0 and widths[2] == 0
    text = "\n".join(info["problems"])
    assert "console error" in text and "boom" in text
    assert "missing-side-file.png" in text
