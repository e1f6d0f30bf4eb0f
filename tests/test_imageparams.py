"""Image-parameter extraction (x, y, S_x, S_y) and ego-motion compensation, against independent references.

Targets are rendered here, independently of the extractor: an exactly area-sampled box (or a
supersampled ellipse) of known extent at a sub-pixel position, blurred by a Gaussian PSF
(scipy.ndimage), optionally over a textured sky with noise and passed through OpenCV's bottom-hat.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from skysentry.errors import DtypeError, InvalidValueError, ShapeError
from skysentry.imageparams import (
    CAMERA_TO_BODY,
    Camera,
    ExtractionConfig,
    ImageParams,
    camera_to_reference_rotation,
    compensate_ego_motion,
    compensate_points,
    euler_to_rotation,
    extract_image_params,
    segment,
    to_camera_centred,
)


def _coverage_1d(n: int, lo: float, hi: float) -> np.ndarray:
    """Fraction of each pixel [i - 0.5, i + 0.5] covered by the interval [lo, hi]."""
    centres = np.arange(n, dtype=np.float64)
    return np.clip(np.minimum(centres + 0.5, hi) - np.maximum(centres - 0.5, lo), 0.0, 1.0)


def render_box(
    shape: tuple[int, int],
    cx: float,
    cy: float,
    w: float,
    h: float,
    *,
    contrast: float = 50.0,
    sigma: float = 0.0,
) -> np.ndarray:
    """Exact area-sampled axis-aligned box of extent w × h centred at (cx, cy), then Gaussian PSF."""
    img = contrast * np.outer(
        _coverage_1d(shape[0], cy - h / 2, cy + h / 2), _coverage_1d(shape[1], cx - w / 2, cx + w / 2)
    )
    if sigma > 0:
        img = ndimage.gaussian_filter(img, sigma, mode="constant", truncate=5.0)
    return img


def render_ellipse(
    shape: tuple[int, int],
    cx: float,
    cy: float,
    a: float,
    b: float,
    *,
    contrast: float = 50.0,
    sigma: float = 0.0,
) -> np.ndarray:
    """Ellipse with semi-axes a (x) and b (y), 16×16 supersampled per pixel, then Gaussian PSF."""
    ss = 16
    off = (np.arange(ss) + 0.5) / ss - 0.5
    ys = (np.arange(shape[0])[:, None] + off[None, :]).ravel()
    xs = (np.arange(shape[1])[:, None] + off[None, :]).ravel()
    inside = ((xs[None, :] - cx) / a) ** 2 + ((ys[:, None] - cy) / b) ** 2 <= 1.0
    img = contrast * inside.reshape(shape[0], ss, shape[1], ss).mean(axis=(1, 3))
    if sigma > 0:
        img = ndimage.gaussian_filter(img, sigma, mode="constant", truncate=5.0)
    return img


# ---------------------------------------------------------------- extraction: clean and blurred targets


def test_clean_box_exact() -> None:
    img = render_box((40, 50), 20.3, 17.6, 6.0, 4.0)
    p = extract_image_params(img, 18, 20)
    assert p.ok and p.frame == "pixel"
    assert p.x == pytest.approx(20.3, abs=1e-9)
    assert p.y == pytest.approx(17.6, abs=1e-9)
    assert p.sx == pytest.approx(6.0, abs=1e-9)
    assert p.sy == pytest.approx(4.0, abs=1e-9)
    assert p.peak == pytest.approx(50.0)


@settings(max_examples=60, deadline=None)
@given(
    cx=st.floats(15.0, 25.0),
    cy=st.floats(15.0, 25.0),
    w=st.floats(3.0, 14.0),
    h=st.floats(3.0, 14.0),
    sigma=st.floats(0.4, 1.2),
)
def test_blurred_box_centroid_and_size(cx: float, cy: float, w: float, h: float, sigma: float) -> None:
    img = render_box((48, 48), cx, cy, w, h, sigma=sigma)
    for cfg in (ExtractionConfig(), ExtractionConfig(size_method="threshold", fraction=0.5)):
        p = extract_image_params(img, int(round(cy)), int(round(cx)), config=cfg)
        assert p.ok
        # symmetric target, symmetric PSF: centroid essentially exact
        assert abs(p.x - cx) < 0.05 and abs(p.y - cy) < 0.05
        # half-maximum extent = geometric extent within a pixel (the requirement)
        assert abs(p.sx - w) < 1.0 and abs(p.sy - h) < 1.0


def render_aircraft(
    shape: tuple[int, int], cx: float, cy: float, span: float, thickness: float
) -> np.ndarray:
    """Head-on silhouette: a 2.4 × 2.4 px fuselage disc and a wing of ``span`` × ``thickness`` px
    (thinner than a pixel), 16×16 supersampled, blurred by a σ = 0.7 px PSF."""
    ss = 16
    off = (np.arange(ss) + 0.5) / ss - 0.5
    ys = (np.arange(shape[0])[:, None] + off[None, :]).ravel()[:, None]
    xs = (np.arange(shape[1])[:, None] + off[None, :]).ravel()[None, :]
    inside = ((xs - cx) ** 2 + (ys - cy) ** 2 <= 1.2**2) | (
        (np.abs(xs - cx) <= span / 2) & (np.abs(ys - cy) <= thickness / 2)
    )
    img = 60.0 * inside.reshape(shape[0], ss, shape[1], ss).mean(axis=(1, 3))
    return ndimage.gaussian_filter(img, 0.7, mode="constant", truncate=5.0)


@pytest.mark.parametrize(("span", "thickness"), [(12.0, 0.3), (16.0, 0.4), (20.0, 0.5)])
def test_thin_wings_are_measured(span: float, thickness: float) -> None:
    """Sub-pixel-thin wings are well below half the fuselage's contrast: the local-plateau edges
    still measure the span; a half-maximum threshold measures the fuselage alone."""
    rng = np.random.default_rng(int(span))
    for _ in range(4):
        cx, cy = rng.uniform(30, 34), rng.uniform(20, 24)
        img = render_aircraft((44, 64), cx, cy, span, thickness)
        p = extract_image_params(img, int(round(cy)), int(round(cx)))
        assert p.ok and abs(p.sx - span) < 1.0, p
        assert abs(p.sy - 2.4) < 1.0, p
        half = extract_image_params(
            img,
            int(round(cy)),
            int(round(cx)),
            config=ExtractionConfig(size_method="threshold", fraction=0.5),
        )
        assert half.sx < 0.5 * span  # the failure the local method exists for


@pytest.mark.parametrize(("a", "b"), [(1.5, 1.5), (3.0, 1.5), (2.0, 4.0), (6.0, 3.0)])
def test_blurred_ellipse_size(a: float, b: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        cx, cy = rng.uniform(18, 22, size=2)
        img = render_ellipse((40, 40), cx, cy, a, b, sigma=0.7)
        p = extract_image_params(img, int(round(cy)), int(round(cx)))
        assert p.ok
        assert abs(p.x - cx) < 0.05 and abs(p.y - cy) < 0.05
        assert abs(p.sx - 2 * a) < 1.0 and abs(p.sy - 2 * b) < 1.0


def test_noisy_dark_target_through_bottom_hat() -> None:
    """The realistic chain: dark aircraft on a textured sky + noise → OpenCV bottom-hat → extraction."""
    rng = np.random.default_rng(11)
    shape = (120, 160)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    sky = 170.0 + 0.2 * yy + 4.0 * ndimage.gaussian_filter(rng.normal(size=shape), 8.0) * 8.0
    errs_c, errs_s = [], []
    for _ in range(12):
        cx, cy = rng.uniform(30, 130), rng.uniform(30, 90)
        w, h = rng.uniform(3.0, 6.0), rng.uniform(3.0, 5.0)
        target = render_box(shape, cx, cy, w, h, contrast=40.0, sigma=0.6)
        frame = sky - target + rng.normal(scale=1.5, size=shape)
        se = cv2.getStructuringElement(cv2.MORPH_RECT, (9, 9))
        morph = cv2.morphologyEx(frame.astype(np.float32), cv2.MORPH_BLACKHAT, se)
        # the detector would declare the peak pixel, possibly a pixel off: declare one pixel away
        p = extract_image_params(morph, int(round(cy)) + 1, int(round(cx)) - 1)
        assert p.ok
        errs_c.append(math.hypot(p.x - cx, p.y - cy))
        errs_s.append(max(abs(p.sx - w), abs(p.sy - h)))
    assert max(errs_c) < 1.0, errs_c  # centroid within a pixel with noise and clutter
    assert np.median(errs_c) < 0.3, errs_c
    assert max(errs_s) < 1.0, errs_s  # sizes within a pixel for targets >= 3 px


def test_dark_polarity_on_raw_frame_large_target() -> None:
    """A close target larger than the first window on the raw frame: window grows, dark polarity."""
    shape = (200, 200)
    img = 180.0 - render_box(shape, 100.4, 90.7, 60.0, 22.0, contrast=60.0, sigma=0.8)
    seg = segment(img, 90, 100, config=ExtractionConfig(polarity="dark"))
    p = seg.params
    assert p.ok
    assert p.x == pytest.approx(100.4, abs=0.05) and p.y == pytest.approx(90.7, abs=0.05)
    assert abs(p.sx - 60.0) < 1.0 and abs(p.sy - 22.0) < 1.0
    assert seg.background == pytest.approx(180.0)
    assert seg.threshold == pytest.approx(180.0 - ExtractionConfig().fraction * 60.0)
    r0, r1, c0, c1 = seg.window
    assert seg.mask.shape == (r1 - r0, c1 - c0)
    assert int(seg.mask.sum()) == p.area
    # edge points span exactly the reported extents
    assert seg.edge_points[:, 0].max() - seg.edge_points[:, 0].min() == pytest.approx(p.sx)
    assert seg.edge_points[:, 1].max() - seg.edge_points[:, 1].min() == pytest.approx(p.sy)


def test_component_selection_ignores_neighbour_blob() -> None:
    img = render_box((40, 60), 15.0, 20.0, 4.0, 4.0, sigma=0.6) + render_box(
        (40, 60), 27.0, 20.0, 8.0, 8.0, sigma=0.6
    )
    p = extract_image_params(img, 20, 15)
    assert abs(p.x - 15.0) < 0.2 and abs(p.sx - 4.0) < 1.0


def test_seed_search_radius_finds_target_off_declared_pixel() -> None:
    img = render_box((30, 30), 14.0, 14.0, 3.0, 3.0)
    p = extract_image_params(img, 12, 16, config=ExtractionConfig(search_radius=2))
    assert p.ok and p.x == pytest.approx(14.0) and (p.row, p.col) == (13, 15)
    # with no search the seed is the declared (background) pixel: not resolved
    q = extract_image_params(img, 11, 17, config=ExtractionConfig(search_radius=0))
    assert not q.ok and math.isnan(q.sx) and math.isnan(q.sy) and q.area == 0


def test_pure_noise_not_resolved() -> None:
    rng = np.random.default_rng(3)
    img = rng.normal(10.0, 2.0, size=(64, 64))
    p = extract_image_params(img, 32, 32, config=ExtractionConfig(min_snr=6.0, max_window=16))
    assert not p.ok


def test_target_at_image_border() -> None:
    img = render_box((30, 30), 1.0, 15.0, 3.0, 5.0)  # left edge at x = -0.5: the image border
    p = extract_image_params(img, 15, 0)
    assert p.ok and p.sx == pytest.approx(3.0) and p.sy == pytest.approx(5.0)


def test_integer_dtypes_match_float() -> None:
    img = np.round(render_box((30, 30), 14.2, 13.7, 5.0, 4.0, contrast=200.0, sigma=0.7))
    pf = extract_image_params(img.astype(np.float32), 14, 14)
    for dt in (np.uint8, np.uint16, np.int32):
        assert extract_image_params(img.astype(dt), 14, 14) == pf


def test_config_json_roundtrip() -> None:
    cfg = ExtractionConfig(fraction=0.4, window=10, polarity="dark")
    assert ExtractionConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(InvalidValueError, match="unknown ExtractionConfig field"):
        ExtractionConfig.from_json('{"fracton": 0.5}')


# ---------------------------------------------------------------- extraction: bad input


@pytest.mark.parametrize(
    ("image", "exc", "match"),
    [
        ([[1.0, 2.0]], DtypeError, "numpy array"),
        (np.zeros((5, 5), dtype=bool), DtypeError, "dtype"),
        (np.zeros((5, 5), dtype=np.complex64), DtypeError, "dtype"),
        (np.zeros(25), ShapeError, "2-dimensional"),
        (np.zeros((3, 5, 5)), ShapeError, "2-dimensional"),
        (np.zeros((0, 5)), ShapeError, "empty"),
    ],
)
def test_bad_image(image: object, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        extract_image_params(image, 0, 0)  # type: ignore[arg-type]


def test_nan_image() -> None:
    img = np.zeros((20, 20))
    img[10, 10] = np.nan
    with pytest.raises(InvalidValueError, match="NaN"):
        extract_image_params(img, 10, 10)
    img = np.zeros((40, 40))
    img[20, 20] = 5.0
    img[1, 1] = np.inf  # outside the search patch, inside a grown window
    with pytest.raises(InvalidValueError, match="NaN or infinite"):
        extract_image_params(img, 20, 20, config=ExtractionConfig(window=19, ring=2))


@pytest.mark.parametrize(
    ("row", "col", "match"),
    [(-1, 0, "row"), (10, 0, "row"), (0, 12, "col"), (1.5, 0, "row"), (0, True, "col")],
)
def test_bad_pixel(row: object, col: object, match: str) -> None:
    with pytest.raises(InvalidValueError, match=match):
        extract_image_params(np.zeros((10, 12)), row, col)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fraction": 0.0}, "fraction"),
        ({"fraction": 1.0}, "fraction"),
        ({"fraction": float("nan")}, "fraction"),
        ({"min_snr": -1.0}, "min_snr"),
        ({"search_radius": -1}, "search_radius"),
        ({"window": 1}, "window"),
        ({"window": 2.5}, "window"),
        ({"window": 16, "max_window": 8}, "max_window"),
        ({"ring": 0}, "ring"),
        ({"ring": 10}, "ring"),
        ({"grow": -1}, "grow"),
        ({"grow": 65}, "grow must be <= 64"),
        ({"grow": 10**6}, "grow must be <= 64"),  # a (2·10⁶+1)² kernel: numpy's MemoryError (3.6 TiB)
        ({"polarity": "both"}, "polarity"),
        ({"size_method": "fwhm"}, "size_method"),
        ({"size_level": 1.0}, "size_level"),
        ({"size_level": 0.0}, "size_level"),
        ({"edge_width": 0}, "edge_width"),
        ({"background": "mean"}, "background"),
    ],
)
def test_bad_config(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidValueError, match=match):
        ExtractionConfig(**kwargs)  # type: ignore[arg-type]


def test_bad_config_type() -> None:
    with pytest.raises(InvalidValueError, match="config"):
        extract_image_params(np.zeros((10, 10)), 5, 5, config={"fraction": 0.5})  # type: ignore[arg-type]


# ---------------------------------------------------------------- camera-centred coordinates


def test_camera_centred() -> None:
    cam = Camera.for_image(640, 480, focal_px=600.0)
    assert (cam.cx, cam.cy) == (319.5, 239.5)
    p = ImageParams(x=400.0, y=100.0, sx=5.0, sy=3.0, row=100, col=400, area=15, peak=9.0, ok=True)
    c = to_camera_centred(p, cam)
    assert (c.x, c.y, c.sx, c.sy, c.frame) == (80.5, -139.5, 5.0, 3.0, "centred")
    with pytest.raises(InvalidValueError, match="frame"):
        to_camera_centred(c, cam)
    assert Camera.from_json(cam.to_json()) == cam


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"focal_px": 0.0, "cx": 0.0, "cy": 0.0}, "focal_px"),
        ({"focal_px": -5.0, "cx": 0.0, "cy": 0.0}, "focal_px"),
        ({"focal_px": 600.0, "cx": float("nan"), "cy": 0.0}, "cx"),
        ({"focal_px": 600.0, "cx": 0.0, "cy": "1"}, "cy"),
    ],
)
def test_bad_camera(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidValueError, match=match):
        Camera(**kwargs)  # type: ignore[arg-type]


def test_bad_image_size_for_camera() -> None:
    with pytest.raises(InvalidValueError, match="width"):
        Camera.for_image(0, 480, focal_px=600.0)


# ---------------------------------------------------------------- ego-motion compensation


F = 600.0


@pytest.mark.parametrize("theta", [-0.6, -0.1, 0.05, 0.3, 0.9])
def test_pure_yaw_hand_worked(theta: float) -> None:
    """Yaw right by θ: a point at bearing atan(x/f) in the camera is at atan(x/f) + θ in the reference."""
    r = camera_to_reference_rotation(0.0, 0.0, theta)
    x = np.array([-200.0, -30.0, 0.0, 45.5, 250.0])
    xr, yr = compensate_points(x, np.zeros_like(x), r, focal_px=F)
    np.testing.assert_allclose(xr, F * np.tan(np.arctan(x / F) + theta), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(yr, 0.0, atol=1e-9)
    # off the horizontal axis: y scales with the ray's depth, y' = y / (cos θ − (x/f) sin θ)
    xr2, yr2 = compensate_points(x, np.full_like(x, 40.0), r, focal_px=F)
    np.testing.assert_allclose(yr2, 40.0 / (math.cos(theta) - x / F * math.sin(theta)), rtol=1e-12)
    np.testing.assert_allclose(xr2, xr, rtol=1e-12, atol=1e-9)


def test_pitch_up_moves_boresight_above_horizon() -> None:
    theta = 0.2  # nose up: what the camera sees on its boresight is θ above the horizon (y up is negative)
    xr, yr = compensate_points(0.0, 0.0, camera_to_reference_rotation(0.0, theta, 0.0), focal_px=F)
    assert float(xr) == pytest.approx(0.0, abs=1e-9)
    assert float(yr) == pytest.approx(-F * math.tan(theta), rel=1e-12)


def test_roll_right_rotates_image() -> None:
    phi = 0.5  # right wing down: a point on the camera's x axis is below the horizon on the right
    x = 120.0
    xr, yr = compensate_points(x, 0.0, camera_to_reference_rotation(phi, 0.0, 0.0), focal_px=F)
    assert float(xr) == pytest.approx(x * math.cos(phi), rel=1e-12)
    assert float(yr) == pytest.approx(x * math.sin(phi), rel=1e-12)


def test_reference_yaw_and_composition() -> None:
    # same heading as the reference → identity
    np.testing.assert_allclose(
        camera_to_reference_rotation(0.0, 0.0, 1.1, reference_yaw=1.1), np.eye(3), atol=1e-12
    )
    # against an independent construction: rotate the earth-frame line of sight with scipy
    from scipy.spatial.transform import Rotation

    roll, pitch, yaw, ref = 0.3, -0.15, 2.0, 1.7
    r_eb = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    np.testing.assert_allclose(euler_to_rotation(roll, pitch, yaw), r_eb, atol=1e-12)
    los_cam = np.array([35.0, -20.0, F])
    los_earth = r_eb @ CAMERA_TO_BODY @ los_cam
    los_ref = CAMERA_TO_BODY.T @ Rotation.from_euler("Z", ref).as_matrix().T @ los_earth
    xr, yr = compensate_points(
        35.0, -20.0, camera_to_reference_rotation(roll, pitch, yaw, reference_yaw=ref), focal_px=F
    )
    assert float(xr) == pytest.approx(F * los_ref[0] / los_ref[2], rel=1e-12)
    assert float(yr) == pytest.approx(F * los_ref[1] / los_ref[2], rel=1e-12)


def test_compensation_makes_a_fixed_target_still() -> None:
    """A distant target fixed in the earth frame, seen through an oscillating attitude, is still after compensation."""
    cam = Camera.for_image(800, 600, focal_px=F)
    target_earth = np.array([1000.0, 150.0, -60.0])  # NED, relative to the own craft
    xs, ys = [], []
    for k in range(20):
        roll, pitch, yaw = 0.4 * math.sin(0.3 * k), 0.1 * math.cos(0.2 * k), 0.05 * k
        v_cam = (euler_to_rotation(roll, pitch, yaw) @ CAMERA_TO_BODY).T @ target_earth
        x_pix, y_pix = F * v_cam[0] / v_cam[2] + cam.cx, F * v_cam[1] / v_cam[2] + cam.cy
        p = ImageParams(x=x_pix, y=y_pix, sx=4.0, sy=2.0, row=0, col=0, area=8, peak=1.0, ok=True)
        q = compensate_ego_motion(p, cam, camera_to_reference_rotation(roll, pitch, yaw))
        assert q.frame == "reference" and (q.sx, q.sy) == (4.0, 2.0)  # sizes untouched by default (the paper)
        xs.append(q.x)
        ys.append(q.y)
    np.testing.assert_allclose(xs, F * 150.0 / 1000.0, rtol=1e-10)
    np.testing.assert_allclose(ys, F * -60.0 / 1000.0, rtol=1e-10)  # 60 m above: y < 0 (y is down)


def test_size_compensation_corners_and_outline() -> None:
    cam = Camera(focal_px=F, cx=100.0, cy=80.0)
    # pure yaw: box corners rotate to a box whose width follows the tangent law
    theta = 0.4
    r = camera_to_reference_rotation(0.0, 0.0, theta)
    p = ImageParams(x=100.0, y=80.0, sx=10.0, sy=6.0, row=80, col=100, area=60, peak=5.0, ok=True)
    q = compensate_ego_motion(p, cam, r, compensate_size=True)
    expected_w = F * (math.tan(math.atan(5.0 / F) + theta) - math.tan(math.atan(-5.0 / F) + theta))
    assert q.sx == pytest.approx(expected_w, rel=1e-9)
    # roll by φ: the rolled image of a level 20 × 4 bar, outline rotated back, recovers 20 × 4
    phi = 0.6
    seg_img = np.zeros((161, 201))
    rr, cc = np.mgrid[0:161, 0:201]
    u, v = cc - cam.cx, rr - cam.cy
    # image of a level bar seen with roll φ: a camera point (u, v) is at reference
    # (u cos φ − v sin φ, u sin φ + v cos φ) (the hand-worked roll case above, extended to v ≠ 0)
    ur = u * math.cos(phi) - v * math.sin(phi)
    vr = u * math.sin(phi) + v * math.cos(phi)
    seg_img[(np.abs(ur) <= 10.0) & (np.abs(vr) <= 2.0)] = 10.0
    seg = segment(seg_img, 80, 100)
    assert seg.params.ok
    r_roll = camera_to_reference_rotation(phi, 0.0, 0.0)
    q2 = compensate_ego_motion(seg.params, cam, r_roll, compensate_size=True, edge_points=seg.edge_points)
    assert abs(q2.sx - 20.0) < 1.5 and abs(q2.sy - 4.0) < 1.5
    # the box-corner variant over-estimates under roll (documented)
    q3 = compensate_ego_motion(seg.params, cam, r_roll, compensate_size=True)
    assert q3.sx > q2.sx + 2.0


def test_compensate_not_ok_keeps_nan_sizes() -> None:
    cam = Camera(focal_px=F, cx=0.0, cy=0.0)
    p = ImageParams(x=3.0, y=4.0, sx=math.nan, sy=math.nan, row=4, col=3, area=0, peak=0.1, ok=False)
    q = compensate_ego_motion(p, cam, np.eye(3), compensate_size=True)
    assert not q.ok and math.isnan(q.sx) and (q.x, q.y) == (3.0, 4.0)
    # a centred input is not shifted again
    c = dataclasses.replace(p, frame="centred")
    assert compensate_ego_motion(c, cam, np.eye(3)).x == 3.0


@pytest.mark.parametrize(
    ("rotation", "exc", "match"),
    [
        (np.eye(2), ShapeError, "rotation"),
        (np.diag([1.0, 1.0, -1.0]), InvalidValueError, "rotation"),
        (2.0 * np.eye(3), InvalidValueError, "rotation"),
        (np.full((3, 3), np.nan), InvalidValueError, "rotation"),
        ("abc", InvalidValueError, "rotation must be real numbers, got str"),  # was numpy's ValueError
        ([[1, 0, 0], [0, 1], [0, 0, 1]], InvalidValueError, "rotation must be real numbers, got list"),
        (np.eye(3, dtype=complex), InvalidValueError, "rotation must be real numbers, got an array of dtype complex128"),
    ],
)
def test_bad_rotation(rotation: np.ndarray, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        compensate_points(1.0, 2.0, rotation, focal_px=F)


def test_behind_reference_camera() -> None:
    with pytest.raises(InvalidValueError, match="behind"):
        compensate_points(0.0, 0.0, camera_to_reference_rotation(0.0, 0.0, math.pi), focal_px=F)


def test_bad_compensation_inputs() -> None:
    cam = Camera(focal_px=F, cx=0.0, cy=0.0)
    p = ImageParams(x=3.0, y=4.0, sx=2.0, sy=2.0, row=4, col=3, area=4, peak=1.0, ok=True)
    with pytest.raises(InvalidValueError, match="focal_px"):
        compensate_points(1.0, 1.0, np.eye(3), focal_px=0.0)
    with pytest.raises(InvalidValueError, match="finite"):
        compensate_points(np.nan, 1.0, np.eye(3), focal_px=F)
    with pytest.raises(InvalidValueError, match="params"):
        compensate_ego_motion((3.0, 4.0), cam, np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="camera"):
        compensate_ego_motion(p, 600.0, np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="frame"):
        compensate_ego_motion(dataclasses.replace(p, frame="reference"), cam, np.eye(3))
    with pytest.raises(ShapeError, match="edge_points"):
        compensate_ego_motion(p, cam, np.eye(3), compensate_size=True, edge_points=np.zeros((3,)))
    with pytest.raises(InvalidValueError, match="roll"):
        camera_to_reference_rotation(float("inf"), 0.0, 0.0)
    with pytest.raises(ShapeError, match="camera_to_body"):
        camera_to_reference_rotation(0.0, 0.0, 0.0, camera_to_body=np.eye(4))


def _ego(change: dict[str, object], **kw: Any) -> ImageParams:
    p = ImageParams(x=3.0, y=4.0, sx=2.0, sy=2.0, row=4, col=3, area=4, peak=1.0, ok=True)
    cam = Camera(focal_px=kw.pop("focal_px", F), cx=0.0, cy=0.0)
    return compensate_ego_motion(dataclasses.replace(p, **change), cam, np.eye(3), **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    [
        # wrong-typed coordinates were numpy's ValueError ('a'), or taken silently ('1.5', 1j)
        (lambda: compensate_points("a", "b", np.eye(3), focal_px=F), InvalidValueError, "x must be real numbers, got str"),
        (lambda: compensate_points(1.0, "1.5", np.eye(3), focal_px=F), InvalidValueError, "y must be real numbers, got str"),
        (lambda: compensate_points(1j, 1.0, np.eye(3), focal_px=F), InvalidValueError, "x must be real numbers, got complex"),
        (lambda: compensate_points([[1.0, 2.0], [3.0]], 1.0, np.eye(3), focal_px=F), InvalidValueError, "x must be real numbers"),
        (lambda: compensate_points([1.0, 2.0], [3.0, 4.0, 5.0], np.eye(3), focal_px=F), ShapeError, "x and y must be broadcastable"),
        # an extreme point gave (inf, inf)
        (lambda: compensate_points(1e308, 1e308, np.eye(3), focal_px=F), InvalidValueError, "too large to compensate"),
        (lambda: camera_to_reference_rotation(0.0, 0.0, 0.0, camera_to_body="x"), InvalidValueError, "camera_to_body must be real numbers"),
        (lambda: _ego({"x": "a"}), InvalidValueError, "params.x must be a real number, got 'a'"),  # was a TypeError
        (lambda: _ego({"y": math.nan}), InvalidValueError, "params.y must be finite"),
        (lambda: _ego({"sx": None}, compensate_size=True), InvalidValueError, "params.sx must be a real number"),
        (lambda: _ego({}, compensate_size=True, edge_points="abc"), InvalidValueError, "edge_points must be real numbers, got str"),
        (lambda: _ego({}, compensate_size=True, edge_points=[[1, 2], [3]]), InvalidValueError, "edge_points must be real numbers"),
        # extents of ±1e308 re-projected at f = 1 are finite, their difference was inf
        (lambda: _ego({}, compensate_size=True, edge_points=[[-1e308, 0.0], [1e308, 0.0]], focal_px=1.0), InvalidValueError, "compensated size is not finite"),
    ],
)
def test_bad_compensation_arguments(call: Callable[[], object], exc: type[Exception], match: str) -> None:
    with pytest.raises(exc) as info:
        call()
    assert match in str(info.value)


# ---------------------------------------------------------------- tracker (per-frame measurement stream)


def test_tracker_follows_a_moving_target_and_compensates() -> None:
    """A target drifting in the image while the camera yaws: declared once, tracked, compensated."""
    from skysentry.imageparams import ImageParamsTracker

    cam = Camera.for_image(160, 120, focal_px=F)
    trk = ImageParamsTracker(cam, track_radius=3)
    bearing = 0.05  # rad, fixed in the reference frame
    rows = []
    for k in range(15):
        yaw = 0.002 * k  # own craft yaws right: the target drifts left in the image
        x_cam = F * math.tan(bearing - yaw)
        cx = cam.cx + x_cam
        img = render_box((120, 160), cx, 60.3, 4.0, 3.0, sigma=0.6)
        declared = (60, int(round(cx))) if k == 0 else None
        m = trk.update(
            img, t=0.07 * k, rotation=camera_to_reference_rotation(0.0, 0.0, yaw), declared=declared
        )
        assert m is not None and m.frame == k
        assert m.seeded_by == ("declaration" if k == 0 else "track")
        assert abs(m.measured.x - cx) < 0.05
        rows.append(m.as_row())
    # compensated x is the fixed bearing's projection, though the image position moved by ~2 px
    np.testing.assert_allclose([r["x"] for r in rows], F * math.tan(bearing), atol=0.05)
    assert rows[0]["px"] - rows[-1]["px"] > 1.5
    assert all(abs(r["sx"] - 4.0) < 1.0 for r in rows)


def test_tracker_gaps_and_drop() -> None:
    from skysentry.imageparams import ImageParamsTracker

    cam = Camera.for_image(40, 40, focal_px=F)
    trk = ImageParamsTracker(cam, max_misses=2)
    blob = render_box((40, 40), 20.0, 20.0, 3.0, 3.0)
    empty = np.zeros((40, 40))
    assert trk.update(blob, t=0.0) is None and not trk.active  # nothing declared yet
    assert trk.update(blob, t=0.1, declared=(20, 20)) is not None and trk.active
    assert trk.update(empty, t=0.2) is None and trk.active  # one miss: a gap
    assert trk.update(empty, t=0.3) is None and not trk.active  # second miss: dropped
    assert trk.update(blob, t=0.4) is None  # no seed until the next declaration
    with pytest.raises(InvalidValueError, match="increase"):
        trk.update(blob, t=0.4, declared=(20, 20))
    with pytest.raises(InvalidValueError, match="declared"):
        trk.update(blob, t=0.5, declared=(20,))  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="t must"):
        trk.update(blob, t=float("nan"))
    trk.reset()
    assert trk.update(blob, t=0.0, declared=(20, 20)) is not None


def test_tracker_bad_arguments() -> None:
    from skysentry.imageparams import ImageParamsTracker

    cam = Camera.for_image(40, 40, focal_px=F)
    with pytest.raises(InvalidValueError, match="camera"):
        ImageParamsTracker(600.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="track_radius"):
        ImageParamsTracker(cam, track_radius=-1)
    with pytest.raises(InvalidValueError, match="max_misses"):
        ImageParamsTracker(cam, max_misses=0)
    with pytest.raises(InvalidValueError, match="prefer"):
        ImageParamsTracker(cam, prefer="hmm")
    with pytest.raises(InvalidValueError, match="config"):
        ImageParamsTracker(cam, config=3)  # type: ignore[arg-type]


def test_tracker_switches_to_raw_frame_when_target_outgrows_the_element() -> None:
    """A dark target approaching: once it is larger than the bottom-hat's 7 × 7 element the
    morphology output hollows it out; the tracker then segments the raw frame."""
    from skysentry.imageparams import ImageParamsTracker

    shape = (100, 140)
    yy, _ = np.mgrid[: shape[0], : shape[1]]
    sky = 180.0 + 0.3 * yy
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (7, 7))
    cam = Camera.for_image(shape[1], shape[0], focal_px=F)
    plain = ImageParamsTracker(cam)
    switching = ImageParamsTracker(cam, raw_switch_px=5.0, raw_polarity="dark")
    errs_plain, errs_switch, sources = [], [], []
    for k, w in enumerate(np.linspace(3.0, 30.0, 10)):
        h = max(0.4 * w, 3.0)  # sizes are checked once the target spans a few pixels
        raw = (sky - render_box(shape, 70.2, 50.4, w, h, contrast=60.0, sigma=0.7)).astype(np.float32)
        morph = cv2.morphologyEx(raw, cv2.MORPH_BLACKHAT, se)
        m1 = plain.update(morph, t=0.07 * k, declared=(50, 70))
        m2 = switching.update(morph, t=0.07 * k, declared=(50, 70), raw=raw)
        assert m2 is not None
        sources.append(m2.source)
        errs_switch.append(max(abs(m2.measured.sx - w), abs(m2.measured.sy - h)))
        errs_plain.append(math.inf if m1 is None else max(abs(m1.measured.sx - w), abs(m1.measured.sy - h)))
    assert sources[0] == "morphology" and sources[-1] == "raw"
    assert max(errs_switch) < 1.0, errs_switch
    assert max(errs_plain[-3:]) > 3.0  # what the switch is for
    with pytest.raises(InvalidValueError, match="raw_switch_px"):
        ImageParamsTracker(cam, raw_switch_px=0.0)
    with pytest.raises(InvalidValueError, match="raw_polarity"):
        ImageParamsTracker(cam, raw_polarity="grey")


def test_plane_background_on_a_sky_gradient() -> None:
    """A large dark target on a raw frame with a strong sky gradient: the plane fit follows the
    gradient; a constant (median) background turns the gradient into noise and loses the target."""
    shape = (160, 200)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    sky = 120.0 + 0.9 * yy + 0.4 * xx
    img = sky - render_box(shape, 100.3, 80.6, 40.0, 14.0, contrast=50.0, sigma=0.7)
    seg = segment(img, 80, 100, config=ExtractionConfig(polarity="dark"))
    p = seg.params
    assert p.ok and abs(p.sx - 40.0) < 1.0 and abs(p.sy - 14.0) < 1.0
    assert p.x == pytest.approx(100.3, abs=0.1) and p.y == pytest.approx(80.6, abs=0.1)
    assert seg.background == pytest.approx(sky[p.row, p.col], abs=1e-6)  # the plane at the seed
    assert seg.noise == pytest.approx(0.0, abs=1e-6)
    q = extract_image_params(img, 80, 100, config=ExtractionConfig(polarity="dark", background="median"))
    assert not q.ok or abs(q.sx - 40.0) > 1.0


def test_split_outline_points() -> None:
    img = render_box((40, 50), 25.0, 20.0, 12.0, 5.0, sigma=0.7)
    seg = segment(img, 20, 25)
    rows, cols = seg.row_edge_points, seg.col_edge_points
    assert rows.shape[0] == seg.n_row_edges and rows.shape[0] + cols.shape[0] == seg.edge_points.shape[0]
    assert rows[:, 0].max() - rows[:, 0].min() == pytest.approx(seg.params.sx)
    assert cols[:, 1].max() - cols[:, 1].min() == pytest.approx(seg.params.sy)
    cam = Camera(focal_px=F, cx=25.0, cy=20.0)
    q = compensate_ego_motion(seg.params, cam, np.eye(3), compensate_size=True, edge_points=(rows, cols))
    assert q.sx == pytest.approx(seg.params.sx) and q.sy == pytest.approx(seg.params.sy)
    with pytest.raises(ShapeError, match=r"edge_points\[1\]"):
        compensate_ego_motion(
            seg.params, cam, np.eye(3), compensate_size=True, edge_points=(rows, np.zeros(3))
        )


def test_tracker_configuration_roundtrip() -> None:
    import json

    from skysentry.imageparams import ImageParamsTracker

    cam = Camera.for_image(64, 48, focal_px=F)
    trk = ImageParamsTracker(
        cam, config=ExtractionConfig(fraction=0.2), compensate_size=True, raw_switch_px=9.0
    )
    data = json.loads(json.dumps(trk.to_dict()))
    again = ImageParamsTracker.from_dict(data)
    assert again.to_dict() == trk.to_dict() and again.camera == cam and again.config.fraction == 0.2
    with pytest.raises(InvalidValueError, match="tracker configuration"):
        ImageParamsTracker.from_dict({**data, "speed": 3})


def test_tracker_failed_update_leaves_its_time_stamp_free() -> None:
    """A frame that raises (a bad image, a declared pixel outside it) is not a frame seen: a retry
    with the same time stamp is measured (it used to fail: "t must increase … 0.0 after 0.0")."""
    from skysentry.errors import SkysentryError
    from skysentry.imageparams import ImageParamsTracker

    cam = Camera.for_image(40, 40, focal_px=F)
    trk = ImageParamsTracker(cam)
    blob = render_box((40, 40), 20.0, 20.0, 3.0, 3.0)
    for bad in ({"image": None, "declared": (20, 20)}, {"image": blob, "declared": (400, 20)}):
        with pytest.raises(SkysentryError):
            trk.update(bad["image"], t=0.0, declared=bad["declared"])  # type: ignore[arg-type]
    m = trk.update(blob, t=0.0, declared=(20, 20))
    assert m is not None and m.frame == 0 and abs(m.measured.x - 20.0) < 0.05


@pytest.mark.parametrize("scale", [1e306, 1e307])
def test_values_that_overflow_the_moments_are_refused(scale: float) -> None:
    """1e307 gave x = y = NaN with ok = True, 1e306 x = y = inf: eq. (1)'s moments overflowed."""
    from skysentry.errors import InvalidValueError

    img = np.zeros((15, 15))
    img[6:9, 5:10] = 4.0
    with pytest.raises(InvalidValueError, match="overflow"):
        extract_image_params(img * scale, 7, 7)
    p = extract_image_params(img * 1e99, 7, 7)  # large but safe: the same centroid
    assert p.ok and abs(p.x - 7.0) < 1e-9 and abs(p.y - 7.0) < 1e-9
