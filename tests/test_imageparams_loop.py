"""The image-parameter stage over a whole encounter, against the pinhole geometry of seed 001 eq. (1)–(2).

An intruder (a flat R_x × R_y target facing the camera) closes head-on with a lateral offset while the
own craft rolls and yaws. Frames are rendered here — each camera pixel's ray is rotated into the level
reference camera and tested against the target's exact projection there (supersampled), Gaussian blur,
sky and noise — and go through the chain the closed loop uses: OpenCV bottom-hat → ImageParamsTracker
(switching to the raw frame once the target outgrows the element) → ego-motion compensation. The
measurements are compared with x = f X/Z and S_x = f R_x/Z, and their rates (quadratic fit over the
last N samples, numpy.polyfit) with eq. (2).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from skysentry.imageparams import Camera, ImageParamsTracker, camera_to_reference_rotation

F = 600.0
W, H = 320, 240
RX, RY = 10.0, 3.0  # target size (m)
X0, Y0 = 25.0, -8.0  # lateral and vertical offset in the reference camera (m): CPA_x = 2.5
V = 100.0  # closing speed (m/s)
DT = 0.07
Z_START, Z_END = 2000.0, 220.0


def _attitude(t: float) -> tuple[float, float, float]:
    return 0.25 * math.sin(1.3 * t), 0.05 * math.sin(0.7 * t + 0.4), 0.08 * math.sin(0.9 * t)


def _corners_in_camera(z: float, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (u, v) in this camera of the target's four corners (a planar rectangle maps
    to a quadrilateral: its axis-aligned extents are the paper's uncompensated S_x, S_y)."""
    cx, cy = (W - 1) / 2.0, (H - 1) / 2.0
    xr, yr = F * X0 / z, F * Y0 / z
    hx, hy = F * RX / (2 * z), F * RY / (2 * z)
    corners = np.array(
        [[xr - hx, yr - hy, F], [xr + hx, yr - hy, F], [xr - hx, yr + hy, F], [xr + hx, yr + hy, F]]
    )
    cam = (rot.T @ corners.T).T
    return F * cam[:, 0] / cam[:, 2] + cx, F * cam[:, 1] / cam[:, 2] + cy


def _render(z: float, rot: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Raw frame: sky 170 + gradient − 60 × (target coverage, 8×8 supersampled, σ = 0.7 px blur) + noise."""
    cx, cy = (W - 1) / 2.0, (H - 1) / 2.0
    xr, yr = F * X0 / z, F * Y0 / z  # target centre in the reference camera
    hx, hy = F * RX / (2 * z), F * RY / (2 * z)
    u, v = _corners_in_camera(z, rot)  # bounding region of the target in this camera
    c0, c1 = int(max(math.floor(u.min()) - 6, 0)), int(min(math.ceil(u.max()) + 7, W))
    r0, r1 = int(max(math.floor(v.min()) - 6, 0)), int(min(math.ceil(v.max()) + 7, H))
    cover = np.zeros((H, W))
    if c1 > c0 and r1 > r0:
        ss = 8
        off = (np.arange(ss) + 0.5) / ss - 0.5
        us = (np.arange(c0, c1)[:, None] + off).ravel()
        vs = (np.arange(r0, r1)[:, None] + off).ravel()
        uu, vv = np.meshgrid(us - cx, vs - cy)
        d = rot @ np.stack([uu.ravel(), vv.ravel(), np.full(uu.size, F)])
        xref, yref = F * d[0] / d[2], F * d[1] / d[2]
        inside = (np.abs(xref - xr) <= hx) & (np.abs(yref - yr) <= hy)
        cover[r0:r1, c0:c1] = (
            inside.reshape(vs.size, us.size).reshape(r1 - r0, ss, c1 - c0, ss).mean(axis=(1, 3))
        )
    rows = np.arange(H, dtype=np.float64)[:, None]
    sky = 170.0 + 0.15 * rows + np.zeros((1, W))
    frame = sky - 60.0 * ndimage.gaussian_filter(cover, 0.7, mode="constant") + rng.normal(0.0, 1.5, (H, W))
    return frame.astype(np.float32)


def _slope(t: np.ndarray, v: np.ndarray) -> float:
    """Rate at the newest sample of a quadratic fitted to the window (seed 001's moving-horizon fit)."""
    a2, a1, _ = np.polyfit(t - t[-1], v, 2)
    return float(a1)


def test_encounter_measurements_follow_the_pinhole_geometry() -> None:
    rng = np.random.default_rng(2)
    camera = Camera.for_image(W, H, focal_px=F)
    tracker = ImageParamsTracker(
        camera, compensate_size=True, raw_switch_px=8.0, raw_polarity="dark", track_radius=4
    )
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (11, 11))
    n = int((Z_START - Z_END) / (V * DT))
    ts, zs, xs, ys, sxs, sys_, raw_x, sources = [], [], [], [], [], [], [], []
    cam_err_sx, cam_err_sy, cam_sy = [], [], []
    for k in range(n):
        t = k * DT
        z = Z_START - V * t
        rot = camera_to_reference_rotation(*_attitude(t))
        frame = _render(z, rot, rng)
        morph = cv2.morphologyEx(frame, cv2.MORPH_BLACKHAT, se)
        declared = None
        if k == 0:  # the detector's declaration: the bottom-hat's peak pixel
            r, c = np.unravel_index(int(np.argmax(morph)), morph.shape)
            declared = (int(r), int(c))
        m = tracker.update(morph, t=t, rotation=rot, declared=declared, raw=frame)
        assert m is not None, f"lost the target at frame {k} (Z = {z:.0f} m)"
        ts.append(t)
        zs.append(z)
        xs.append(m.compensated.x)
        ys.append(m.compensated.y)
        sxs.append(m.compensated.sx)
        sys_.append(m.compensated.sy)
        raw_x.append(m.measured.x - camera.cx)
        sources.append(m.source)
        u, v = _corners_in_camera(z, rot)
        cam_err_sx.append(abs(m.measured.sx - (u.max() - u.min())))
        cam_err_sy.append(abs(m.measured.sy - (v.max() - v.min())))
        cam_sy.append(v.max() - v.min())
    t_a, z_a = np.array(ts), np.array(zs)
    x_true, y_true = F * X0 / z_a, F * Y0 / z_a
    sx_true, sy_true = F * RX / z_a, F * RY / z_a
    # eq. (1): centroid within a pixel (sub-pixel, in fact), sizes within a pixel once ≥ 3 px
    assert np.max(np.abs(np.array(xs) - x_true)) < 0.5
    assert np.max(np.abs(np.array(ys) - y_true)) < 0.5
    big = sy_true >= 3.0
    assert big.sum() > 40
    assert np.max(np.abs(np.array(sxs) - sx_true)[big]) < 1.0
    assert np.max(np.abs(np.array(sys_) - sy_true)[big]) < 1.0
    assert sources[0] == "morphology" and sources[-1] == "raw"
    # the measured (uncompensated) sizes are the extents of the target's image in this camera ...
    seen = np.array(cam_sy) >= 3.0
    assert np.max(np.array(cam_err_sx)[seen]) < 1.0
    assert np.max(np.array(cam_err_sy)[seen]) < 1.0
    # ... which under roll differ from the level sizes by far more than a pixel (the latent size
    # velocities behind seed 001's false alarms, Section VI); size compensation removed that above
    assert np.max(np.abs(np.array(cam_sy) - sy_true)) > 3.0
    # eq. (2): rates of the measured series near the end (N = 20) against the closed form
    n_fit = 20
    t_tc = z_a[-1] / V
    dsx_true = F * RX / V / t_tc**2  # dS/dt = f R_V / t_TC^2 (closing: S grows)
    dx_true = F * X0 / V / t_tc**2
    dsx = _slope(t_a[-n_fit:], np.array(sxs)[-n_fit:])
    dx = _slope(t_a[-n_fit:], np.array(xs)[-n_fit:])
    assert abs(dsx - dsx_true) < 0.15 * dsx_true
    assert abs(dx - dx_true) < 0.15 * dx_true
    # eq. (3): CPA = (dx/dt)/(dS_x/dt) = X0 / R_x = 2.5
    assert abs(dx / dsx - X0 / RX) < 0.5
    # without compensation the attitude motion swamps the position rate (why Section IV compensates)
    dx_raw = _slope(t_a[-n_fit:], np.array(raw_x)[-n_fit:])
    assert abs(dx_raw - dx_true) > 3.0 * abs(dx - dx_true)
