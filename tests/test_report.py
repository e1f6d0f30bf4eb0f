"""Report builder, figure helpers and overlay video (the browser check is in test_report_browser.py)."""

from __future__ import annotations

import base64
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np
import pytest
from matplotlib.figure import Figure

from skysentry.errors import DtypeError, InputError, InvalidValueError, ShapeError, StateError
from skysentry.report import (
    CODECS,
    OverlayVideoWriter,
    Report,
    draw_overlay,
    markdown_to_html,
    plot_detection_statistics,
    plot_encounter_views,
    plot_frame_with_detection,
    plot_image_parameters,
    to_display,
)


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))


def _tags(text: str) -> list[tuple[str, dict[str, str | None]]]:
    p = _Collect()
    p.feed(text)
    return p.tags


# ---------------------------------------------------------------- HTML builder


def test_markdown_subset_and_escaping() -> None:
    out = markdown_to_html(
        "Hello **bold** and *it* with `a<b>`\n\n- one\n- <two>\n\n1. first\n2. second\n\n## Head"
    )
    assert "<strong>bold</strong>" in out and "<em>it</em>" in out
    assert "<code>a&lt;b&gt;</code>" in out
    assert "<ul><li>one</li><li>&lt;two&gt;</li></ul>" in out
    assert "<ol><li>first</li><li>second</li></ol>" in out
    assert "<h4>Head</h4>" in out
    assert "<script>" not in markdown_to_html("<script>alert(1)</script>")
    # products like 2*3*4 are not italics
    assert "<em>" not in markdown_to_html("2*3*4 = 24")


def test_report_is_self_contained(tmp_path: Path) -> None:
    fig = Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1], [1, 0])
    png = Report("p").figure(fig).html()
    r = Report("A <report>", subtitle="sub")
    r.section("One").text("text").key_values(
        {"range": (1234.7, "m"), "time": (4.2137, "s"), "decision": "C", "nmac": False}
    )
    r.section("Two").table({"a": [1, 2], "b": [0.5, float("nan")]}, caption="t")
    r.figure(fig, "a figure")
    data = base64.b64decode(re.search(r"base64,([^\"]+)", png).group(1))  # type: ignore[union-attr]
    r.figure(data, "from bytes")
    path = r.write(tmp_path / "sub" / "r.html")
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "<title>A &lt;report&gt;</title>" in text
    tags = _tags(text)
    assert not [t for t, _ in tags if t == "script"]
    for tag, attrs in tags:
        for key in ("src", "href"):
            value = attrs.get(key)
            if value is not None:
                assert value.startswith(("data:", "#")), (tag, key, value[:60])
    imgs = [a for t, a in tags if t == "img"]
    assert len(imgs) == 2
    for a in imgs:
        src = a["src"]
        assert src is not None and src.startswith("data:image/png;base64,")
        decoded = cv2.imdecode(
            np.frombuffer(base64.b64decode(src.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR
        )
        assert decoded is not None and decoded.shape[0] > 50 and decoded.shape[1] > 50
    assert [a["id"] for t, a in tags if t == "h2"] == ["s1", "s2"]
    assert ">1235<" in text and ">4.21<" in text and "<td>–</td>" in text and ">no<" in text
    assert "Figure 2. from bytes" in text


def test_table_forms() -> None:
    rows = Report("t").table([{"a": 1, "b": "x"}, {"a": 2, "c": True}]).html()
    assert '<th class="s">c</th>' in rows and ">yes<" in rows
    listed = Report("t").table([[1, 2.0], [3, np.float32(4.5)]], header=["p", "q"]).html()
    assert "<td>4.5</td>" in listed
    with pytest.raises(InvalidValueError, match="different lengths"):
        Report("t").table({"a": [1], "b": [1, 2]})
    with pytest.raises(InvalidValueError, match="header"):
        Report("t").table([[1, 2]])
    with pytest.raises(InvalidValueError, match="row 1"):
        Report("t").table([[1, 2], [3]], header=["a", "b"])
    with pytest.raises(InvalidValueError, match="dict of columns"):
        Report("t").table("abc")  # type: ignore[arg-type]


def test_report_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(InvalidValueError, match="title"):
        Report("")
    r = Report("t")
    with pytest.raises(InvalidValueError, match="section title"):
        r.section("  ")
    with pytest.raises(InvalidValueError, match="text"):
        r.text(3)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="PNG"):
        r.figure(b"GIF89a....")
    with pytest.raises(InvalidValueError, match="Figure or PNG"):
        r.figure("plot.png")
    with pytest.raises(InvalidValueError, match="pairs"):
        r.key_values([("a", 1, 2)])  # type: ignore[list-item]
    with pytest.raises(InputError, match="not found"):
        r.video(tmp_path / "missing.webm")
    (tmp_path / "v.mkv").write_bytes(b"x")
    with pytest.raises(InvalidValueError, match="browsers do not play"):
        r.video(tmp_path / "v.mkv", embed=True)


def test_video_embed_or_link(tmp_path: Path) -> None:
    frame = np.full((24, 32), 100, np.uint8)
    with OverlayVideoWriter(tmp_path / "v.webm", fps=10.0) as vw:
        for _ in range(3):
            vw.write(frame)
    with OverlayVideoWriter(tmp_path / "videos" / "v.mkv", fps=10.0) as vw:
        vw.write(frame)
    r = Report("t").video(tmp_path / "v.webm", "embedded").video(tmp_path / "videos" / "v.mkv", "linked")
    r.video(tmp_path / "v.webm", "forced link", embed=False)
    text = r.write(tmp_path / "out" / "r.html").read_text(encoding="utf-8")
    tags = _tags(text)
    videos = [a for t, a in tags if t == "video"]
    assert len(videos) == 1 and (videos[0]["src"] or "").startswith("data:video/webm;base64,")
    links = [a["href"] for t, a in tags if t == "a" and not (a.get("href") or "").startswith("#")]
    assert links == ["../videos/v.mkv", "../v.webm"]  # relative to the report's folder
    # the small size limit links instead of embedding
    small = Report("t").video(tmp_path / "v.webm", embed_limit=10).html(base_dir=tmp_path)
    assert "<video" not in small and 'href="v.webm"' in small


def test_write_is_atomic(tmp_path: Path) -> None:
    target = tmp_path / "r.html"
    target.write_text("old", encoding="utf-8")
    r = Report("t")
    r._parts.append(object())  # type: ignore[arg-type]  # a part that cannot be rendered
    with pytest.raises(TypeError):
        r.write(target)
    assert target.read_text(encoding="utf-8") == "old"
    assert sorted(os.listdir(tmp_path)) == ["r.html"]
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    with pytest.raises(OSError):
        Report("t").write(blocker / "r.html")


# ---------------------------------------------------------------- figures


def _texts(fig: Figure) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts] + [
        t.get_text() for ax in fig.axes for t in (ax.get_legend().get_texts() if ax.get_legend() else [])
    ]


def test_encounter_views_min_separation() -> None:
    t = np.linspace(0.0, 20.0, 201)
    own = np.c_[20.0 * t, np.zeros_like(t), np.full_like(t, -100.0)]
    intruder = np.c_[600.0 - 20.0 * t, np.full_like(t, 30.0), np.full_like(t, -110.0)]
    avoid = own.copy()
    avoid[:, 1] = -np.clip(t - 5.0, 0.0, None) * 10.0
    fig = plot_encounter_views(own, intruder, own_avoid=avoid, decision_index=50, title="head-on")
    texts = _texts(fig)
    # closed form: they meet at t = 15 s; the miss vector is (0, 30, -10) m without avoidance
    assert f"min sep {np.hypot(30.0, 10.0):.0f} m" in texts
    with_avoid = min(np.linalg.norm(avoid - intruder, axis=1))
    assert f"min sep {with_avoid:.0f} m" in texts
    assert "decision" in texts
    assert len(fig.axes) == 2


def test_encounter_views_bad_inputs() -> None:
    own = np.zeros((5, 3))
    own[:, 0] = np.arange(5)
    with pytest.raises(ShapeError, match="own"):
        plot_encounter_views(np.zeros((5, 2)), own)
    with pytest.raises(ShapeError, match="intruder"):
        plot_encounter_views(own, np.zeros((4, 3)))
    with pytest.raises(InvalidValueError, match="NaN"):
        plot_encounter_views(own, np.full((5, 3), np.nan))
    with pytest.raises(ShapeError, match="intruder_avoid"):
        plot_encounter_views(own, own + 1, own_avoid=np.zeros((7, 3)))
    with pytest.raises(InvalidValueError, match="without own_avoid"):
        plot_encounter_views(own, own + 1, intruder_avoid=own)
    with pytest.raises(InvalidValueError, match="decision_index"):
        plot_encounter_views(own, own + 1, decision_index=9)


def test_frame_with_detection() -> None:
    frame = np.full((60, 80), 150, np.uint8)
    frame[30:33, 40:44] = 90
    fig = plot_frame_with_detection(frame, row=31, col=41, box=(41.5, 31.0, 4.0, 3.0), zoom=8, title="t")
    assert len(fig.axes) == 1 and len(fig.axes[0].child_axes) == 1  # frame + inset
    inset = fig.axes[0].child_axes[0]
    # the inset shows exactly the zoomed crop, in pixel coordinates
    extent = inset.images[0].get_extent()
    assert extent == [32.5, 49.5, 39.5, 22.5]
    np.testing.assert_array_equal(inset.images[0].get_array(), frame[23:40, 33:50])
    plot_frame_with_detection(np.dstack([frame] * 3), row=1, col=78)  # colour frame, detection near a corner
    with pytest.raises(InvalidValueError, match="row"):
        plot_frame_with_detection(frame, row=70, col=5)
    with pytest.raises(InvalidValueError, match="zoom"):
        plot_frame_with_detection(frame, row=5, col=5, zoom=1)
    with pytest.raises(InvalidValueError, match="box"):
        plot_frame_with_detection(frame, row=5, col=5, box=(1.0, 2.0, 3.0))
    with pytest.raises(ShapeError, match="frame"):
        plot_frame_with_detection(np.zeros((4, 4, 2)), row=1, col=1)
    with pytest.raises(InvalidValueError, match="display_range"):
        plot_frame_with_detection(frame, row=5, col=5, display_range=(5.0, 5.0))


def test_detection_statistics() -> None:
    t = np.arange(10) * 0.07
    fig = plot_detection_statistics(
        t,
        {"greedy1": np.linspace(0, 1, 10), "isd_log10": np.logspace(0, 3, 10)},
        thresholds={"greedy1": 0.5},
        declarations={"greedy1": 0.35},
        log_scale=["isd_log10"],
    )
    assert len(fig.axes) == 2 and fig.axes[1].get_yscale() == "log"
    assert "threshold 0.5" in _texts(fig) and "first declaration 0.35" in _texts(fig)
    with pytest.raises(InvalidValueError, match="at least one"):
        plot_detection_statistics(t, {})
    with pytest.raises(InvalidValueError, match="'isd'"):
        plot_detection_statistics(t, {"greedy1": t}, thresholds={"isd": 3.0})
    with pytest.raises(ShapeError, match="greedy1"):
        plot_detection_statistics(t, {"greedy1": t[:5]})


def test_image_parameters_limits_and_exceedance() -> None:
    t = np.arange(50) * 0.07
    params = {"x": t, "y": 0 * t, "sx": 1 + t, "sy": 1 + 0.5 * t}
    rates = {"x": np.full(50, 0.1), "sx": np.linspace(0.0, 1.0, 50)}
    limit = np.full(50, 0.5)
    fig = plot_image_parameters(
        t, params, rates=rates, limits={"x": 0.3, "sx": limit}, decision_time=2.0, decision="C"
    )
    assert len(fig.axes) == 8
    sx_rate_ax = fig.axes[6]  # row 2, column 3
    # first exceedance of dS_x/dt = k/49 > 0.5 is at k = 25
    marks = [ln for ln in sx_rate_ax.lines if ln.get_marker() == "o"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(t[25])
    # x never exceeds its limit: no mark
    assert not [ln for ln in fig.axes[4].lines if ln.get_marker() == "o"]
    assert "decision C at 2.00 s" in _texts(fig)
    # (lo, hi) form and parameters only
    plot_image_parameters(t, params, rates={"y": 0 * t}, limits={"y": (-1.0, np.full(50, 2.0))})
    assert len(plot_image_parameters(t, params).axes) == 4
    with pytest.raises(InvalidValueError, match="missing key"):
        plot_image_parameters(t, {"x": t})
    with pytest.raises(InvalidValueError, match="unknown parameter"):
        plot_image_parameters(t, params, rates={"z": t})
    with pytest.raises(ShapeError, match="limits"):
        plot_image_parameters(t, params, rates={"x": t}, limits={"x": np.ones(3)})
    with pytest.raises(InvalidValueError, match="decision_time"):
        plot_image_parameters(t, params, decision_time=float("nan"))


# ---------------------------------------------------------------- overlay video


def test_to_display_ranges() -> None:
    assert to_display(np.array([[0, 65535]], np.uint16))[0, :, 0].tolist() == [0, 255]
    assert to_display(np.array([[0.0, 1.0]]))[0, :, 0].tolist() == [0, 255]
    assert to_display(np.array([[0.0, 200.0]]))[0, :, 0].tolist() == [0, 200]
    assert to_display(np.array([[10.0, 20.0]]), display_range=(10.0, 20.0))[0, :, 0].tolist() == [0, 255]
    with pytest.raises(DtypeError):
        to_display(np.zeros((4, 4), bool))
    with pytest.raises(ShapeError):
        to_display(np.zeros((4, 4, 2)))
    with pytest.raises(InvalidValueError, match="NaN"):
        to_display(np.full((2, 2), np.nan))


def test_draw_overlay_geometry() -> None:
    frame = np.zeros((40, 50), np.uint8)
    out = draw_overlay(frame, box=(20.0, 10.0, 10.0, 8.0), box_colour=(0, 255, 0))
    green = np.all(out == (0, 255, 0), axis=2)
    rows, cols = np.nonzero(green)
    # box centred on pixel (row 10, col 20), 10 × 8 px: edges at x = 15, 25 and y = 6, 14; outline 2 px outside
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (13, 27, 4, 16)
    tight = draw_overlay(frame, box=(20.0, 10.0, 10.0, 8.0), box_colour=(0, 255, 0), box_pad=0)
    rt, ct = np.nonzero(np.all(tight == (0, 255, 0), axis=2))
    assert (ct.min(), ct.max(), rt.min(), rt.max()) == (15, 25, 6, 14)
    # up-scaled ×3: the same box in output pixels
    out3 = draw_overlay(frame, box=(20.0, 10.0, 10.0, 8.0), box_colour=(0, 255, 0), scale=3)
    assert out3.shape == (120, 150, 3)
    r3, c3 = np.nonzero(np.all(out3 == (0, 255, 0), axis=2))
    # centre pixel (20, 10) → output (61, 31); half-sizes 15 + 2 and 12 + 2
    assert (c3.min(), c3.max(), r3.min(), r3.max()) == (44, 78, 17, 45)
    cross = draw_overlay(frame, crosshair=(25.0, 20.0), crosshair_colour=(0, 0, 255))
    cr, cc = np.nonzero(np.all(cross == (0, 0, 255), axis=2))
    assert set(cr[cc == 25]) and np.all(cr[cc != 25] == 20)  # arms on the crosshair's row and column
    assert not np.all(cross[20, 25] == (0, 0, 255))  # a gap at the centre keeps the target visible
    txt = draw_overlay(frame, text=["hello"])
    assert txt[:20].max() > 150 and txt[25:].max() == 0  # anti-aliased text in the top-left band only
    with pytest.raises(InvalidValueError, match="box"):
        draw_overlay(frame, box=(1.0, 2.0, -3.0, 4.0))
    with pytest.raises(InvalidValueError, match="crosshair"):
        draw_overlay(frame, crosshair=(1.0,))
    with pytest.raises(InvalidValueError, match="scale"):
        draw_overlay(frame, scale=0)
    with pytest.raises(InvalidValueError, match="box_pad"):
        draw_overlay(frame, box=(1.0, 2.0, 3.0, 4.0), box_pad=-1)


def test_video_roundtrip_lossless(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 256, (36, 48), dtype=np.uint8) for _ in range(6)]
    path = tmp_path / "v.mkv"
    with OverlayVideoWriter(path, fps=14.3, scale=2) as vw:
        for k, f in enumerate(frames):
            vw.write(f, box=(20.0, 15.0, 4.0, 3.0), crosshair=(30.0, 10.0), text=[f"{k}"])
    assert vw.frames == 6 and path.is_file()
    cap = cv2.VideoCapture(str(path))
    got = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        got.append(img)
    cap.release()
    assert len(got) == 6
    for k, (f, img) in enumerate(zip(frames, got, strict=True)):
        expected = draw_overlay(f, box=(20.0, 15.0, 4.0, 3.0), crosshair=(30.0, 10.0), text=[f"{k}"], scale=2)
        np.testing.assert_array_equal(img, expected)  # FFV1 is lossless


@pytest.mark.parametrize("suffix", sorted(CODECS))
def test_video_every_codec_readable(tmp_path: Path, suffix: str, capfd: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / f"v{suffix}"
    with OverlayVideoWriter(path, fps=10.0) as vw:
        for k in range(4):
            vw.write(np.full((32, 48), 40 * k, np.uint8))
    # nothing from FFmpeg on file descriptor 2 (the .webm writer printed "tag 0x30385056/'VP80' is not
    # supported with codec id 139 …" from C in every demo)
    assert capfd.readouterr().err == ""
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == 4


def test_video_failure_leaves_no_file(tmp_path: Path) -> None:
    path = tmp_path / "v.mkv"
    with pytest.raises(ShapeError, match="size"), OverlayVideoWriter(path, fps=10.0) as vw:
        vw.write(np.zeros((32, 48), np.uint8))
        vw.write(np.zeros((30, 48), np.uint8))
    assert os.listdir(tmp_path) == []
    with pytest.raises(RuntimeError, match="boom"), OverlayVideoWriter(path, fps=10.0) as vw:
        vw.write(np.zeros((32, 48), np.uint8))
        raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []
    with pytest.raises(StateError, match="no frames"), OverlayVideoWriter(path, fps=10.0):
        pass
    assert os.listdir(tmp_path) == []
    with pytest.raises(StateError, match="closed"):
        vw.write(np.zeros((32, 48), np.uint8))


def test_video_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(InvalidValueError, match="suffix"):
        OverlayVideoWriter(tmp_path / "v.mp4", fps=10.0)
    with pytest.raises(InvalidValueError, match="fps"):
        OverlayVideoWriter(tmp_path / "v.mkv", fps=0.0)
    with pytest.raises(InvalidValueError, match="scale"):
        OverlayVideoWriter(tmp_path / "v.mkv", fps=10.0, scale=2.5)  # type: ignore[arg-type]
    with OverlayVideoWriter(tmp_path / "v.mkv", fps=10.0) as vw:
        with pytest.raises(InvalidValueError, match="writer"):
            vw.write(np.zeros((8, 8), np.uint8), scale=2)
        vw.write(np.zeros((8, 8), np.uint8))
    assert (tmp_path / "v.mkv").is_file()


# ---------------------------------------------------------------- encounter report


def _straight_encounter() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 20.0, 401)
    own = np.c_[20.0 * t, np.zeros_like(t), np.full_like(t, -100.0)]
    intruder = np.c_[800.0 - 30.0 * t, np.full_like(t, 40.0), np.full_like(t, -100.0)]
    return t, own, intruder


def test_range_and_nmac_helpers() -> None:
    from skysentry.report.encounter import nmac, range_at

    t, own, intr = _straight_encounter()
    # closed form: along-track gap 800 − 50 t, lateral 40 m
    for when in (0.0, 3.3, 16.0, 19.99):
        assert range_at(t, own, intr, when) == pytest.approx(np.hypot(800.0 - 50.0 * when, 40.0), rel=1e-9)
    assert nmac(own, intr)  # 40 m lateral, same altitude: inside 152.4 m / 30.48 m
    intr_high = intr.copy()
    intr_high[:, 2] -= 31.0  # 31 m above: outside the ±100 ft cylinder
    assert not nmac(own, intr_high)
    with pytest.raises(InvalidValueError, match="outside the trajectory"):
        range_at(t, own, intr, 25.0)


def test_encounter_report_headline_numbers(tmp_path: Path) -> None:
    from skysentry.report import EncounterRecord, write_encounter_report

    t, own0, intr = _straight_encounter()
    own = own0.copy()
    own[:, 1] = -np.clip(t - 10.0, 0.0, None) * 15.0  # turn away after the decision at 10 s
    record = EncounterRecord(
        t=t,
        own=own,
        intruder=intr,
        own_no_avoid=own0,
        intruder_no_avoid=intr,
        decision="C",
        decision_time=10.0,
        first_detection_time=4.0,
        first_detection_rule="greedy2",
        extra={"true CPA": (40.0, "m")},
        config={"perception": "vision"},
    )
    text = write_encounter_report(record, tmp_path / "r.html").read_text(encoding="utf-8")
    r_det = np.hypot(800.0 - 200.0, 40.0)
    r_dec = np.hypot(800.0 - 500.0, 40.0)
    sep = float(np.min(np.linalg.norm(intr - own, axis=1)))
    assert f"first declared at <strong>{r_det:.0f} m</strong>" in text
    assert f"decision <strong>C</strong> came at t = 10.00 s at {r_dec:.0f} m" in text
    assert f"missed the intruder by <strong>{sep:.0f} m</strong> (without avoidance: 40 m)" in text
    assert "true CPA" in text and "run configuration" in text
    # four sections without snapshots/statistics/params/video: outcome, geometry, configuration
    assert [a["id"] for t_, a in _tags(text) if t_ == "h2"] == ["s1", "s2", "s3"]


def test_encounter_report_bad_inputs(tmp_path: Path) -> None:
    from skysentry.report import EncounterRecord, write_encounter_report

    t, own, intr = _straight_encounter()
    with pytest.raises(InvalidValueError, match="record"):
        write_encounter_report({"t": t}, tmp_path / "r.html")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="intruder"):
        write_encounter_report(EncounterRecord(t=t, own=own, intruder=intr[:5]), tmp_path / "r.html")
    with pytest.raises(InvalidValueError, match="increasing"):
        write_encounter_report(EncounterRecord(t=t[::-1], own=own, intruder=intr), tmp_path / "r.html")
    with pytest.raises(InvalidValueError, match="together"):
        write_encounter_report(
            EncounterRecord(t=t, own=own, intruder=intr, own_no_avoid=own), tmp_path / "r.html"
        )
    with pytest.raises(InvalidValueError, match="decision"):
        write_encounter_report(
            EncounterRecord(t=t, own=own, intruder=intr, decision="maybe"), tmp_path / "r.html"
        )
    with pytest.raises(InvalidValueError, match="detection_t"):
        write_encounter_report(
            EncounterRecord(t=t, own=own, intruder=intr, statistics={"greedy1": t}), tmp_path / "r.html"
        )
    with pytest.raises(InvalidValueError, match="outside the trajectory"):
        write_encounter_report(
            EncounterRecord(t=t, own=own, intruder=intr, first_detection_time=-3.0), tmp_path / "r.html"
        )
    assert not (tmp_path / "r.html").exists()


# ---------------------------------------------------------------- campaign figures


def test_decision_vs_cpa_percentages() -> None:
    from skysentry.report import plot_decision_vs_cpa

    cpa = np.array([0, 0, 0, 0, 20, 20, 120, 120, 120, 120, 0, 120], dtype=float)
    dec = ["C", "C", "C", "NC", "C", None, "NC", "NC", "C", "", "C", "NC"]
    size = np.array([1.2] * 10 + [60.0, 60.0])
    fig = plot_decision_vs_cpa(cpa, dec, groups=size, group_label="R")
    top, bottom = fig.axes
    lines = {ln.get_label(): ln for ln in top.lines}
    small = lines["R 1.2"]
    np.testing.assert_array_equal(small.get_xdata(), [0.0, 20.0, 120.0])
    np.testing.assert_allclose(small.get_ydata(), [75.0, 50.0, 25.0])  # 3/4, 1/2, 1/4 C
    np.testing.assert_allclose(lines["R 60.0"].get_ydata(), [100.0, 0.0])
    undecided = {ln.get_label(): ln for ln in bottom.lines}["R 1.2"]
    np.testing.assert_allclose(undecided.get_ydata(), [0.0, 50.0, 25.0])
    with pytest.raises(InvalidValueError, match="decision values"):
        plot_decision_vs_cpa([0.0], ["maybe"])
    with pytest.raises(ShapeError, match="decision"):
        plot_decision_vs_cpa([0.0, 1.0], ["C"])
    with pytest.raises(ShapeError, match="groups"):
        plot_decision_vs_cpa([0.0, 1.0], ["C", "NC"], groups=[1.0])


def test_detection_ranges_histogram() -> None:
    from skysentry.report import plot_detection_ranges

    ranges = np.array([2400.0, 2500.0, np.nan, 1800.0, 1900.0, 2000.0])
    groups = np.array(["a", "a", "a", "b", "b", "b"])
    fig = plot_detection_ranges(ranges, groups=groups, group_label="sky", bins=4)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["sky a: 67 % detected, median 2450 m", "sky b: 100 % detected, median 1900 m"]
    counts = [p.get_xy() for p in fig.axes[0].patches]
    assert len(counts) == 2
    assert plot_detection_ranges([np.nan, np.nan]).axes[0].get_legend().get_texts()[0].get_text() == (
        "0 % detected"
    )
    with pytest.raises(InvalidValueError, match=">= 0"):
        plot_detection_ranges([-1.0])
    with pytest.raises(InvalidValueError, match="bins"):
        plot_detection_ranges([1.0], bins=0)


def test_record_fields_from_timeline_feed_the_plot(tmp_path: Path) -> None:
    from skysentry.report import EncounterRecord, record_fields_from_timeline, write_encounter_report

    n = 40
    t = np.arange(n) * 0.07
    cols = {"t": t, "x": 0.1 * t, "y": 0 * t, "sx": 2 + t, "sy": 1 + t}
    cols |= {"dx": np.r_[np.full(5, np.nan), np.full(n - 5, 0.1)], "dy": np.zeros(n), "dsx": np.ones(n)}
    cols |= {"dsy": np.ones(n), "x_lim": np.full(n, 0.5), "s_lim": np.linspace(0.5, 2.0, n)}
    fields = record_fields_from_timeline(cols)
    np.testing.assert_array_equal(fields["limits"]["sy"], cols["s_lim"])
    np.testing.assert_array_equal(fields["rates"]["sx"], cols["dsx"])
    tt, own, intr = _straight_encounter()
    text = write_encounter_report(
        EncounterRecord(t=tt, own=own, intruder=intr, **fields), tmp_path / "r.html"
    ).read_text(encoding="utf-8")
    assert "Image parameters and decision" in text
    with pytest.raises(InvalidValueError, match="missing: dsy"):
        record_fields_from_timeline({k: v for k, v in cols.items() if k != "dsy"})
    with pytest.raises(ShapeError, match="'x_lim'"):
        record_fields_from_timeline(cols | {"x_lim": np.ones(3)})
