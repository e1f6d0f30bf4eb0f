"""The review page (``evaluate --out DIR`` → ``DIR/review.html``): which cards it holds, on hand-built
tables, and the page itself in headless Chromium (``tests/_browser.py``): no console errors, nothing
fetched, every image decodes."""

from __future__ import annotations

import re

import numpy as np

from _browser import Browser, inspect_page
from skysentry.cli import main
from skysentry.evaluate.review import review_items
from skysentry.evaluate.runner import Evaluation
from test_calibrate import FPSS, TRACKS, TRUTHS, up
from test_calibrate_cli import write_seq


def test_cards_on_hand_built_tables():
    ev = Evaluation(results={}, truths=TRUTHS, tracks={n: {"g": t} for n, t in TRACKS.items()}, fps=FPSS)
    items = review_items(ev, {"g": up(0.75)}, margin=3.0, worst=2, late_s=0.3, gap_s=0.2)
    fa = [i for i in items if i.kind == "false alarm"]
    # the two largest off-target statistics, P frame 3 (0.9) and Q frame 8 (0.85, beside the target)
    assert [(i.sequence, i.frame, i.statistic) for i in fa] == [("P", 3, 0.9), ("Q", 8, 0.85)]
    assert all(i.above for i in fa) and fa[0].peak == (30, 30)
    # Q's target appears at frame 5 and is first declared correctly at frame 10: 0.5 s > 0.3 s → late
    late = [i for i in items if i.kind == "late"]
    assert [(i.sequence, i.frame) for i in late] == [("Q", 10)] and abs(late[0].latency_s - 0.5) < 1e-12
    # at a threshold above every correct statistic Q is missed, shown at its best chance (0.95, frame 10)
    items = review_items(ev, {"g": 0.99}, margin=3.0, worst=0, late_s=0.3, gap_s=0.2)
    assert [(i.kind, i.sequence, i.frame, i.statistic) for i in items] == [("missed", "Q", 10, 0.95)]
    assert not items[0].above
    # a nearby lower false alarm of the same run is not shown twice
    items = review_items(ev, {"g": 0.99}, margin=3.0, worst=3, late_s=0.3, gap_s=0.2)
    fa = [(i.sequence, i.frame) for i in items if i.kind == "false alarm"]
    assert fa[:2] == [("P", 3), ("Q", 8)] and ("P", 5) not in fa


def test_review_page_in_chromium(browser: Browser, tmp_path, capsys):
    root = tmp_path / "ds"
    write_seq(root, "a_target", onset=8, seed=1)
    write_seq(root, "b_clutter", onset=None, seed=2, blob=True)
    write_seq(root, "c_target", onset=4, seed=3, blob=True)
    th = tmp_path / "th.json"
    assert main(["calibrate", str(root), "--far", "0", "--out", str(th), "--border", "2"]) == 0
    out = tmp_path / "ev"
    rc = main(["evaluate", str(root), "--border", "2", "--thresholds", str(th), "--out", str(out),
               "--review-worst", "3", "--late", "0.01"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    page = out / "review.html"
    text = page.read_text()
    n_cards = len(re.findall(r'<div class="card ', text))
    n_fa = len(re.findall(r'<div class="card fa"', text))
    assert n_fa == 3 * 4  # three per rule, four rules (every sequence has off-target frames)
    assert n_cards > n_fa  # and some missed or late targets (--late 0.01: every confirmed declaration)
    assert "At the fixed thresholds" in text and "Zero-false-alarm thresholds" in text
    for name in ("a_target", "b_clutter", "c_target"):
        assert f'id="seq-{name}"' in text
    info = inspect_page(browser, page)
    assert info["problems"] == []
    assert info["n_scripts"] == 0 and info["title"] == "skysentry review"
    assert len(info["images"]) == 2 * n_cards  # a crop and a strip per card
    crops = info["images"][0::2]
    for img in info["images"]:
        assert img["complete"] and img["w"] > 0 and img["h"] > 0, img
    for img in crops:  # 48 x 48 px crops (the frame is 40 x 56: 40 rows) upscaled 4 x
        assert (img["w"], img["h"]) == (4 * 48, 4 * 40), img
    assert np.all([img["w"] > 100 for img in info["images"]])
