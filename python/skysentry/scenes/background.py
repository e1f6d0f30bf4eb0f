"""Procedural backgrounds: sky gradient, textured clouds with small dark blob features, ground.

The background is rendered once per scene onto a canvas larger than the image by ``max_shift_px`` on
every side; each frame is then a sub-pixel translated crop of it (camera jitter, own-attitude changes and
cloud drift are rotations of a camera looking at a background at infinity, which for small angles are
translations of the image by ``f · angle`` pixels).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy.special import ndtri

from .config import SceneConfig

__all__ = ["Background", "fbm"]


def fbm(
    shape: tuple[int, int],
    scale_px: float,
    rng: np.random.Generator,
    *,
    octaves: int = 5,
    persistence: float = 0.5,
    min_scale_px: float = 1.5,
) -> np.ndarray:
    """Fractal (fractional-Brownian-like) noise: a sum of octaves of bicubically upsampled white noise.

    Octave ``o`` has feature size ``scale_px / 2**o`` and amplitude ``persistence**o``. The result is
    normalised to zero mean and unit standard deviation (float32).
    """
    h, w = shape
    out = np.zeros((h, w), dtype=np.float32)
    amp = 1.0
    for o in range(octaves):
        s = scale_px / (2.0**o)
        if s < min_scale_px:
            break
        gh = max(2, int(math.ceil(h / s)) + 3)
        gw = max(2, int(math.ceil(w / s)) + 3)
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        up = cv2.resize(grid, (int(round(gw * s)), int(round(gh * s))), interpolation=cv2.INTER_CUBIC)
        oy = int(rng.integers(0, max(1, up.shape[0] - h)))
        ox = int(rng.integers(0, max(1, up.shape[1] - w)))
        out += amp * up[oy : oy + h, ox : ox + w]
        amp *= persistence
    out -= out.mean()
    sd = float(out.std())
    if sd > 0:
        out /= sd
    return out


class Background:
    """The scene's background canvas and its ground-truth sky region.

    Parameters
    ----------
    scene : SceneConfig
    rng : numpy.random.Generator
    """

    def __init__(self, scene: SceneConfig, rng: np.random.Generator) -> None:
        cam = scene.camera
        self.margin = int(math.ceil(scene.max_shift_px)) + 4
        m = self.margin
        self.shape = (cam.height + 2 * m, cam.width + 2 * m)
        hc, wc = self.shape
        f = cam.f_px
        cx, cy = cam.principal_point
        rows = np.arange(hc, dtype=np.float32) - m
        cols = np.arange(wc, dtype=np.float32) - m
        # Sky radiance: linear in elevation (zenith darker than horizon) plus a lateral gradient.
        if scene.ground is not None:
            horizon = scene.ground.horizon_row
        else:
            horizon = cy + f * math.tan(math.radians(5.0))  # horizon a little below the image centre
        elev = np.arctan2(horizon - rows, f)  # radians above the horizon, per row
        frac = np.clip(elev / (math.pi / 2), 0.0, 1.0)[:, None]
        lateral = (cols / max(1.0, cam.width - 1) - 0.5)[None, :] * scene.sky_lateral_gradient
        sky = scene.sky_horizon + (scene.sky_zenith - scene.sky_horizon) * frac + lateral
        sky = sky.astype(np.float32)

        # Clouds: fractal noise thresholded to the requested coverage, with ragged edges and texture.
        cl = scene.clouds
        density = np.zeros(self.shape, dtype=np.float32)
        blobs = np.zeros(self.shape, dtype=np.float32)
        if cl.coverage > 0:
            # no octave finer than min_feature_px: cloud structure smaller than that is the blobs' job
            n = fbm(self.shape, cl.scale_px, rng, octaves=6, min_scale_px=cl.min_feature_px)
            if cl.edge_texture > 0:
                n = n + cl.edge_texture * fbm(
                    self.shape,
                    max(cl.min_feature_px, cl.scale_px / 16),
                    rng,
                    octaves=3,
                    min_scale_px=cl.min_feature_px,
                )
                n /= math.sqrt(1 + cl.edge_texture**2)
            tau = float(ndtri(1.0 - cl.coverage)) if cl.coverage < 1 else -1e9
            density = np.clip((n - tau) / cl.softness, 0.0, 1.0).astype(np.float32)
            if cl.shading > 0:
                tex = fbm(
                    self.shape,
                    max(cl.min_feature_px, cl.scale_px / 12),
                    rng,
                    octaves=3,
                    min_scale_px=cl.min_feature_px,
                )
                shade = cl.shading * tex * density
            else:
                shade = np.zeros_like(density)
            sky = sky + density * (cl.brightness - sky) + shade
            # Small dark blob-like cloud features (clutter), placed where there is cloud.
            cloudy = np.flatnonzero(density.ravel() > 0.25)
            n_blobs = int(round(cl.blob_density * cloudy.size / 1e4))
            if n_blobs > 0 and cloudy.size > 0:
                idx = rng.choice(cloudy, size=n_blobs, replace=True)
                br, bc = np.divmod(idx, wc)
                sig = rng.uniform(cl.blob_sigma_px[0], cl.blob_sigma_px[1], n_blobs)
                # log-uniform depths: many faint features, a few strong ones
                lo, hi = max(cl.blob_contrast[0], 1e-6), max(cl.blob_contrast[1], 1e-6)
                amp = np.exp(rng.uniform(np.log(lo), np.log(hi), n_blobs))
                elong = rng.uniform(1.0, 2.0, n_blobs)
                for r, c, s, a, e in zip(br, bc, sig, amp, elong, strict=True):
                    half = int(math.ceil(3 * s * e))
                    r0, r1 = max(0, r - half), min(hc, r + half + 1)
                    c0, c1 = max(0, c - half), min(wc, c + half + 1)
                    yy = (np.arange(r0, r1) - r)[:, None]
                    xx = (np.arange(c0, c1) - c)[None, :]
                    blobs[r0:r1, c0:c1] -= a * np.exp(-0.5 * ((xx / (s * e)) ** 2 + (yy / s) ** 2))
            sky = sky + blobs * np.clip(density * 2, 0, 1)
        self.cloud_density = density

        # Ground with a tree line / buildings above the horizon.
        self.sky_truth = np.ones(self.shape, dtype=bool)
        if scene.ground is not None:
            g = scene.ground
            tree = np.clip(fbm((1, wc), 12.0, rng, octaves=3)[0], 0, None)
            tree = np.minimum(tree / 2.0, 1.0) * g.tree_height_px
            # image row y is canvas row y + m; ground where the image row is below the tree-line top
            ground_mask = np.arange(hc)[:, None] >= (horizon - tree + m)[None, :]
            tex = g.texture * fbm(self.shape, 24.0, rng, octaves=5, persistence=0.8, min_scale_px=1.0)
            ground = g.radiance + tex
            sky = np.where(ground_mask, ground, sky)
            self.sky_truth = ~ground_mask
        if cam.psf_sigma_px > 0:
            sky = cv2.GaussianBlur(sky, (0, 0), cam.psf_sigma_px)
        self.canvas = np.ascontiguousarray(sky, dtype=np.float32)

    def crop(
        self, shift_xy: tuple[float, float], out_shape: tuple[int, int], *, mask: bool = False
    ) -> np.ndarray:
        """The image seen when the background appears shifted by ``shift_xy`` = (dx, dy) pixels.

        A positive ``dx`` moves scene content to the right (larger column).
        """
        h, w = out_shape
        m = self.margin
        dx, dy = shift_xy
        mat = np.array([[1.0, 0.0, dx - m], [0.0, 1.0, dy - m]], dtype=np.float64)
        src = self.sky_truth.astype(np.uint8) if mask else self.canvas
        interp = cv2.INTER_NEAREST if mask else cv2.INTER_LINEAR
        out = cv2.warpAffine(src, mat, (w, h), flags=interp, borderMode=cv2.BORDER_REFLECT)
        return out.astype(bool) if mask else out
