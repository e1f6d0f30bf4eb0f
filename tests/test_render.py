"""Renderer: truth vs an independent projection of the vertex set, Koschmieder contrast, noise, layout."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull

from skysentry.cli import main
from skysentry.errors import InputError, InvalidValueError, ShapeError
from skysentry.evaluate.dataset import load_sequence
from skysentry.scenes import (
    CameraConfig,
    CloudConfig,
    Encounter,
    EncounterConfig,
    Renderer,
    SceneConfig,
    SequenceConfig,
    cessna172,
    head_on_attitude,
    koschmieder_transmission,
    render_sequence,
)
from skysentry.scenes.paper15 import Paper15Config, paper15_sequences

FLAT = dict(coverage=0.0, drift_px_per_frame=(0.0, 0.0))


def flat_scene(**cam) -> SceneConfig:
    c = dict(width=96, height=72, focal_px=600.0, jitter_px=0.0, psf_sigma_px=0.7)
    c.update(cam)
    return SceneConfig(
        camera=CameraConfig(**c),
        clouds=CloudConfig(**FLAT),
        sky_zenith=0.7,
        sky_horizon=0.7,
        sky_lateral_gradient=0.0,
        visibility_m=8000.0,
    )


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    return cv2.Rodrigues(np.array([pitch, yaw, roll]))[0] @ head_on_attitude()


def test_box_matches_cv2_projectpoints():
    r = Renderer(flat_scene())
    pos = np.array([4.0, -2.5, 900.0])
    att = rotation(0.2, -0.1, 0.3)
    _, truth = r.radiance(0, pos, intruder_attitude=att)
    f = r.camera.f_px
    cx, cy = r.camera.principal_point
    k = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    body = cessna172().vertices
    rvec = cv2.Rodrigues(att)[0]
    pts, _ = cv2.projectPoints(body, rvec, pos, k, None)
    pts = pts.reshape(-1, 2)
    assert truth.present
    assert truth.w == pytest.approx(np.ptp(pts[:, 0]), abs=1e-6)
    assert truth.h == pytest.approx(np.ptp(pts[:, 1]), abs=1e-6)
    assert pts[:, 0].min() <= truth.x <= pts[:, 0].max()
    assert truth.range_m == pytest.approx(np.linalg.norm(pos))


def _reference_area(r: Renderer, pos, att, step=0.02) -> tuple[float, float, float]:
    """Silhouette area and centroid by point-in-hull tests on a fine grid (scipy hulls, matplotlib paths)."""
    f = r.camera.f_px
    cx, cy = r.camera.principal_point
    polys = []
    for part in cessna172().parts:
        v = part @ att.T + pos
        p = np.stack([cx + f * v[:, 0] / v[:, 2], cy + f * v[:, 1] / v[:, 2]], axis=1)
        polys.append(MplPath(p[ConvexHull(p).vertices]))
    allp = np.concatenate([pp.vertices for pp in polys])
    xs = np.arange(allp[:, 0].min() - 1, allp[:, 0].max() + 1, step)
    ys = np.arange(allp[:, 1].min() - 1, allp[:, 1].max() + 1, step)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    inside = np.zeros(len(pts), bool)
    for pp in polys:
        inside |= pp.contains_points(pts)
    area = inside.sum() * step * step
    return area, pts[inside, 0].mean(), pts[inside, 1].mean()


@pytest.mark.parametrize("z", [150.0, 400.0])
def test_silhouette_area_and_centroid_match_reference(z):
    r = Renderer(flat_scene(psf_sigma_px=0.0))
    pos = np.array([1.3, 0.7, z])
    att = rotation(0.5, 0.2, 0.1)
    rad, truth = r.radiance(0, pos, intruder_attitude=att)
    area, xr, yr = _reference_area(r, pos, att)
    assert truth.area_px == pytest.approx(area, rel=0.03)
    assert truth.x == pytest.approx(xr, abs=0.05) and truth.y == pytest.approx(yr, abs=0.05)
    # the image itself: integrated darkening = t · (L_sky - L0) · area, centroid = truth centroid
    bg = r.radiance(0, None)[0]
    d = (bg - rad).astype(np.float64)
    t = koschmieder_transmission(truth.range_m, 8000.0)
    assert d.sum() == pytest.approx(t * (0.7 - 0.25) * truth.area_px, rel=1e-3)
    yy, xx = np.mgrid[: d.shape[0], : d.shape[1]]
    assert (d * xx).sum() / d.sum() == pytest.approx(truth.x, abs=0.05)
    assert (d * yy).sum() / d.sum() == pytest.approx(truth.y, abs=0.05)


def test_subpixel_placement():
    r = Renderer(flat_scene())
    z = 1500.0
    bg = r.radiance(0, None)[0]
    cents = []
    for dx_px in (0.0, 0.25, 0.5):
        rad, truth = r.radiance(0, (dx_px * z / 600.0, 0.0, z))
        d = (bg - rad).astype(np.float64)
        xx = np.arange(d.shape[1])[None, :]
        cents.append(((d * xx).sum() / d.sum(), truth.x))
    for (c, t), dx_px in zip(cents, (0.0, 0.25, 0.5), strict=True):
        assert t - cents[0][1] == pytest.approx(dx_px, abs=1e-3)
        assert c - cents[0][0] == pytest.approx(dx_px, abs=0.03)


def test_koschmieder_definition():
    # visibility = range at which contrast falls to 2 %
    assert koschmieder_transmission(8000.0, 8000.0) == pytest.approx(0.02, rel=2e-3)
    assert koschmieder_transmission(0.0, 5000.0) == 1.0
    with pytest.raises(InvalidValueError, match="visibility_m"):
        koschmieder_transmission(1.0, 0.0)


def test_contrast_falls_with_range_as_koschmieder():
    """Integrated contrast · R² (removing the 1/R² of the projected area) ∝ exp(-3.912 R / V)."""
    r = Renderer(flat_scene(width=64, height=48))
    bg = r.radiance(0, None)[0].astype(np.float64)
    vals = []
    ranges = np.array([300.0, 600.0, 1200.0, 2400.0])
    for z in ranges:
        rad, truth = r.radiance(0, (0.0, 0.0, z))
        # area ∝ 1/R²: use the analytic head-on frontal area at this range
        contrast = (bg - rad).sum() / 0.7
        vals.append(contrast * z * z)
    vals = np.array(vals)
    expected = np.exp(-3.912 * ranges / 8000.0)
    ratio = vals / expected
    assert np.all(np.diff(vals) < 0)
    assert ratio == pytest.approx(np.full(4, ratio[0]), rel=0.04)  # residual: rasterisation of thin parts


def test_noise_model_and_quantisation():
    cam = dict(exposure_electrons=10000.0, read_noise_electrons=30.0, psf_sigma_px=0.0, width=128, height=128)
    r = Renderer(flat_scene(**cam))
    img, truth = r.frame(3)
    assert img.dtype == np.uint8 and not truth.present
    e = 0.7 * 10000.0
    sd_dn = math.sqrt(e + 30.0**2) * 255 / 10000.0
    assert img.mean() == pytest.approx(0.7 * 255, abs=0.1)
    assert img.std() == pytest.approx(math.sqrt(sd_dn**2 + 1 / 12), rel=0.05)
    again, _ = r.frame(3)
    assert np.array_equal(img, again)
    other, _ = r.frame(4)
    assert not np.array_equal(img, other)
    r16 = Renderer(flat_scene(bit_depth=16, **cam))
    assert r16.frame(0)[0].dtype == np.uint16


def test_jitter_is_stationary_ar1():
    sc = SceneConfig(
        camera=CameraConfig(width=32, height=32, jitter_px=0.5, jitter_corr=0.8), clouds=CloudConfig(**FLAT)
    )
    r = Renderer(sc)
    j = np.array([r.jitter(k) for k in range(4000)])
    assert j.std(axis=0) == pytest.approx([0.5, 0.5], rel=0.1)
    lag1 = np.corrcoef(j[1:, 0], j[:-1, 0])[0, 1]
    assert lag1 == pytest.approx(0.8, abs=0.05)


def test_intruder_moves_with_jitter():
    sc = SceneConfig(
        camera=CameraConfig(width=64, height=48, jitter_px=0.5, focal_px=600.0), clouds=CloudConfig(**FLAT)
    )
    r = Renderer(sc)
    for k in (0, 5):
        _, t = r.radiance(k, (0.0, 0.0, 800.0))
        jx, jy = r.jitter(k)
        assert t.x == pytest.approx(31.5 + jx, abs=0.02)


def test_encounter_kinematics():
    enc = EncounterConfig(
        heading_offset_deg=0.0, miss_lateral_m=0.0, miss_vertical_m=0.0, onset_frame=5, onset_range_m=3000.0
    )
    e = Encounter(enc, fps=10.0)
    assert e.closing_speed == pytest.approx(85.0)  # ScanEagle 25 m/s + Cessna 60 m/s head-on
    assert e.position_camera(4) is None
    p5, p6 = e.position_camera(5), e.position_camera(6)
    assert np.linalg.norm(p5) == pytest.approx(3000.0)
    assert np.linalg.norm(p5) - np.linalg.norm(p6) == pytest.approx(8.5)
    assert p5[2] == pytest.approx(3000.0)  # straight ahead on the boresight


def test_aircraft_dimensions():
    c = cessna172()
    assert c.span_m == pytest.approx(11.0) and c.length_m == pytest.approx(8.3)


def test_render_sequence_layout_round_trip(tmp_path):
    sc = SceneConfig(
        camera=CameraConfig(width=64, height=48, focal_px=300.0),
        clouds=CloudConfig(coverage=0.4, scale_px=20.0),
    )
    cfg = SequenceConfig(scene=sc, encounter=EncounterConfig(onset_frame=3, onset_range_m=800.0), n_frames=6)
    out = render_sequence(cfg, tmp_path / "seq")
    info = load_sequence(out)
    assert info.n_frames == 6 and info.truth.onset == 3 and info.polarity == "dark"
    assert info.truth.range_m[3] == pytest.approx(800.0, abs=0.05)
    assert np.isnan(info.truth.x[:3]).all()
    assert SequenceConfig.from_dict(json.loads((out / "render.json").read_text())) == cfg
    with pytest.raises(InputError, match="already exists"):
        render_sequence(cfg, out)
    assert not list(tmp_path.glob(".seq.*"))  # no temporary folder left behind


def test_render_mkv_is_lossless(tmp_path):
    sc = SceneConfig(
        camera=CameraConfig(width=64, height=48), clouds=CloudConfig(coverage=0.5, scale_px=20.0)
    )
    cfg = SequenceConfig(scene=sc, encounter=None, n_frames=3, fmt="mkv")
    out = render_sequence(cfg, tmp_path / "v")
    cap = cv2.VideoCapture(str(out / "video.mkv"))
    from skysentry.scenes import iter_sequence

    for img, _ in iter_sequence(cfg):
        ok, got = cap.read()
        assert ok and np.array_equal(cv2.cvtColor(got, cv2.COLOR_BGR2GRAY), img)


def test_paper15_set():
    seqs = paper15_sequences(Paper15Config(width=64, height=48, n_frames=20))
    assert (
        len([n for n in seqs if n.startswith("case")]) == 15
        and len([n for n in seqs if n.startswith("clutter")]) == 3
    )
    for name, s in seqs.items():
        if name.startswith("case"):
            assert s.encounter.onset_frame == 12 and s.scene.intruder == "cessna172"
            assert 80 < Encounter(s.encounter, 10.0).closing_speed <= 85.0 + 1e-9
        else:
            assert s.encounter is None
    assert paper15_sequences(Paper15Config(seed=1)) != paper15_sequences(Paper15Config(seed=2))


def test_cli_render_paper15(tmp_path):
    out = tmp_path / "p15"
    assert (
        main(
            [
                "render",
                "paper15",
                "--out",
                str(out),
                "--size",
                "48x32",
                "--frames",
                "4",
                "--encounters",
                "1",
                "--clutter",
                "1",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == ["case01", "clutter01", "paper15.json"]
    assert len(list((out / "case01" / "frames").glob("*.png"))) == 4


def test_cli_render_bad_input(tmp_path, capsys):
    assert main(["render", "paper15", "--out", str(tmp_path / "x"), "--size", "big"]) == 2
    assert main(["render", str(tmp_path / "missing.json"), "--out", str(tmp_path / "y")]) == 2
    assert "cannot read render config" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(width=0), "camera.width"),
        (dict(fps=-1.0), "camera.fps"),
        (dict(bit_depth=12), "camera.bit_depth"),
        (dict(jitter_corr=1.0), "camera.jitter_corr"),
        (dict(hfov_deg=float("nan")), "camera.hfov_deg"),
    ],
)
def test_bad_camera(kwargs, name):
    with pytest.raises(InvalidValueError, match=name):
        CameraConfig(**kwargs)


def test_bad_scene_and_frame_args():
    with pytest.raises(InvalidValueError, match="clouds.coverage"):
        CloudConfig(coverage=1.5)
    with pytest.raises(InvalidValueError, match="intruder"):
        SceneConfig(intruder="b747")
    with pytest.raises(InvalidValueError, match="unknown field"):
        SceneConfig.from_dict({"colour": 1})
    r = Renderer(flat_scene())
    with pytest.raises(InvalidValueError, match="intruder_position"):
        r.frame(0, (1.0, float("nan"), 5.0))
    with pytest.raises(ShapeError, match="intruder_attitude"):
        r.frame(0, (0.0, 0.0, 100.0), intruder_attitude=np.eye(2))
    with pytest.raises(InvalidValueError, match="max_shift_px"):
        r.frame(0, None, own_shift_px=(1e4, 0.0))
    with pytest.raises(InvalidValueError, match="frame index"):
        r.frame(-1)


def test_own_attitude_shift_moves_the_background():
    sc = SceneConfig(
        camera=CameraConfig(width=64, height=48, jitter_px=0.0, focal_px=100.0),
        clouds=CloudConfig(coverage=0.6, scale_px=12.0, drift_px_per_frame=(0.0, 0.0)),
    )
    r = Renderer(sc)
    dx, dy = r.own_shift_px(-0.02, 0.0)  # turn left by 0.02 rad: the scene moves right by f·tan(0.02)
    assert dx == pytest.approx(100.0 * math.tan(0.02)) and dy == 0.0
    a = r.radiance(0, None)[0]
    b = r.radiance(0, None, own_shift_px=(2.0, 0.0))[0]
    assert np.allclose(b[:, 10:-10], a[:, 8:-12], atol=1e-5)
