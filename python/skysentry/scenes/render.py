"""Frame renderer: background crop + intruder silhouette + Koschmieder attenuation + optics + noise.

The per-frame API (:meth:`Renderer.frame`) takes the intruder's position in the camera frame (metres)
so a closed-loop simulator can render what its camera sees; :func:`render_sequence` drives it along an
:class:`~skysentry.scenes.config.EncounterConfig` and writes a sequence in the dataset layout.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from .._numbers import real_number
from ..errors import InvalidValueError, ShapeError
from .aircraft import AircraftModel, get_aircraft
from .background import Background
from .config import SceneConfig

__all__ = [
    "FrameTruth",
    "KOSCHMIEDER_CONSTANT",
    "Renderer",
    "head_on_attitude",
    "koschmieder_transmission",
    "project_points",
]

#: ln(1/0.02): the contrast threshold of 2 % that defines meteorological visibility (Koschmieder).
KOSCHMIEDER_CONSTANT = 3.912


def koschmieder_transmission(range_m: float | np.ndarray, visibility_m: float) -> float | np.ndarray:
    """Fraction of an object's intrinsic contrast that survives ``range_m`` of haze.

    Koschmieder's law: the apparent contrast against the horizon sky is ``C(R) = C₀ exp(-σ R)`` with the
    extinction coefficient ``σ = 3.912 / V`` for a visibility ``V`` (the range at which contrast falls to 2 %).
    """
    vis = real_number(visibility_m)
    if vis is None or not vis > 0:  # None or 'a' was a TypeError
        raise InvalidValueError(f"visibility_m must be > 0, got {visibility_m!r}")
    r = _numbers("range_m", range_m)
    if not np.all(np.isfinite(r) & (r >= 0)):  # NaN gave NaN, -1e308 inf
        raise InvalidValueError(f"range_m must be finite and >= 0, got {range_m!r:.60}")
    with np.errstate(over="ignore"):  # 1e308 m of haze: exp(-inf) = 0, no contrast left
        return np.exp(-KOSCHMIEDER_CONSTANT * r / vis)  # type: ignore[no-any-return]


def _numbers(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array, or InvalidValueError naming ``name`` ('a' was numpy's ValueError)."""
    a = np.asarray(value) if not isinstance(value, str) else None
    if a is None or a.dtype.kind not in "iuf":
        raise InvalidValueError(f"{name} must be real numbers, got {value!r:.60}")
    return a.astype(np.float64)


def head_on_attitude(heading_offset_rad: float = 0.0) -> np.ndarray:
    """Rotation body → camera of an intruder flying straight at the camera (turned by ``heading_offset_rad``).

    Camera frame: X right, Y down, Z along the boresight. Intruder body frame: x forward, y right, z down.
    """
    a = real_number(heading_offset_rad)
    if a is None or not math.isfinite(a):  # NaN: a NaN matrix
        raise InvalidValueError(f"heading_offset_rad must be a finite number, got {heading_offset_rad!r}")
    c, s = math.cos(a), math.sin(a)
    # head-on: forward = -Z, right wing = -X, down = +Y; then yaw by the offset about the camera Y axis.
    base = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    yaw = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return yaw @ base


def project_points(points_cam: np.ndarray, f_px: float, cx: float, cy: float) -> np.ndarray:
    """Pinhole projection of camera-frame points (K×3, Z forward) to pixel (column, row) coordinates.

    A typed error for what is not K×3 finite numbers (a list or a 1-D array was a TypeError or an
    IndexError), a non-finite ``f_px``, ``cx``, ``cy``, or a point whose projection is not finite (Z = 0)."""
    p = _numbers("points_cam", points_cam)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ShapeError(f"points_cam must have shape (K, 3), got {p.shape}")
    for name, v in (("f_px", f_px), ("cx", cx), ("cy", cy)):
        if (x := real_number(v)) is None or not math.isfinite(x):
            raise InvalidValueError(f"{name} must be a finite number, got {v!r}")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        uv = _project(p, f_px, cx, cy)
    if not np.all(np.isfinite(uv)):
        raise InvalidValueError("points_cam: a point has no finite projection (Z = 0, or too large)")
    return uv


def _project(points_cam: np.ndarray, f_px: float, cx: float, cy: float) -> np.ndarray:
    z = points_cam[:, 2]
    return np.stack([cx + f_px * points_cam[:, 0] / z, cy + f_px * points_cam[:, 1] / z], axis=1)


def _thickness(points: np.ndarray) -> float:
    """Approximate thickness (area / largest extent) of the convex hull of 2-D points, pixels."""
    hull = cv2.convexHull(points.astype(np.float32)).reshape(-1, 2)
    if hull.shape[0] < 3:
        return 0.0
    area = float(cv2.contourArea(hull))
    d = hull[:, None, :] - hull[None, :, :]
    extent = float(np.sqrt((d**2).sum(-1)).max())
    return area / extent if extent > 0 else 0.0


def _rasterise(parts2d: list[np.ndarray], r0: int, c0: int, nrows: int, ncols: int, s: int) -> np.ndarray:
    """Point-sampled coverage (0/1, float32) of the union of convex parts on an ``s``× supersampled grid.

    Sub-pixel ``j`` of pixel ``c`` has its centre at ``c - 0.5 + (j + 0.5) / s``. Each sub-row is cut by
    each part's convex hull analytically (the x-interval between its edge crossings), so sampling is
    exact: no boundary sub-pixels are added (unlike ``cv2.fillConvexPoly``, which inflates thin shapes).
    """
    ys = r0 - 0.5 + (np.arange(nrows * s) + 0.5) / s
    xs = c0 - 0.5 + (np.arange(ncols * s) + 0.5) / s
    inside = np.zeros((ys.size, xs.size), dtype=bool)
    for p in parts2d:
        hull = cv2.convexHull(p.astype(np.float32)).reshape(-1, 2).astype(np.float64)
        if hull.shape[0] < 3:
            continue
        a, b = hull, np.roll(hull, -1, axis=0)
        dy = b[:, 1] - a[:, 1]
        ok = dy != 0
        a, b, dy = a[ok], b[ok], dy[ok]
        t = (ys[None, :] - a[:, 1:2]) / dy[:, None]  # edges × rows
        valid = (t >= 0) & (t <= 1)
        x = a[:, 0:1] + t * (b[:, 0:1] - a[:, 0:1])
        xl = np.where(valid, x, np.inf).min(axis=0)
        xr = np.where(valid, x, -np.inf).max(axis=0)
        rows = np.flatnonzero(xr > xl)
        if rows.size:
            inside[rows] |= (xs[None, :] >= xl[rows, None]) & (xs[None, :] < xr[rows, None])
    return inside.astype(np.float32)


@dataclass(frozen=True)
class FrameTruth:
    """Ground truth of one rendered frame.

    ``x`` is the column and ``y`` the row of the silhouette's area centroid; ``w``, ``h`` the size of the
    bounding box of the projected vertex set; ``size_px`` = max(w, h); ``area_px`` the silhouette area in
    pixels; ``transmission`` the Koschmieder factor exp(-3.912 R / V). NaN fields when absent.
    """

    frame: int
    present: bool
    x: float = math.nan
    y: float = math.nan
    w: float = math.nan
    h: float = math.nan
    range_m: float = math.nan
    size_px: float = math.nan
    area_px: float = math.nan
    transmission: float = math.nan

    def to_dict(self) -> dict[str, float | int | bool]:
        return asdict(self)


class Renderer:
    """Render frames of one scene.

    Parameters
    ----------
    scene : SceneConfig
        The camera, sky, clouds, optional ground, visibility and intruder model.

    Notes
    -----
    The canvas (sky, clouds, blobs, ground) is drawn once; each frame costs one sub-pixel warp of the
    canvas, a small supersampled patch for the intruder, and the noise draw.

    Examples
    --------
    >>> from skysentry.scenes import Renderer, SceneConfig, CameraConfig
    >>> r = Renderer(SceneConfig(camera=CameraConfig(width=64, height=48)))
    >>> img, truth = r.frame(0, intruder_position=(0.0, 0.0, 2000.0))
    >>> img.shape, truth.present
    ((48, 64), True)
    """

    def __init__(self, scene: SceneConfig) -> None:
        if not isinstance(scene, SceneConfig):
            raise InvalidValueError(f"scene must be a SceneConfig, got {type(scene).__name__}")
        self.scene = scene
        self.camera = scene.camera
        self.aircraft: AircraftModel = get_aircraft(scene.intruder)
        self._bg_rng = np.random.default_rng([scene.seed, 1])
        self.background = Background(scene, self._bg_rng)
        self._jit_rng = np.random.default_rng([scene.seed, 2])
        self._jitter = np.zeros((0, 2))
        self._supersample = 8

    # -- camera motion ---------------------------------------------------------------------------------
    def jitter(self, k: int) -> tuple[float, float]:
        """Residual camera jitter (dx, dy) in pixels at frame ``k`` (AR(1), deterministic per seed)."""
        if k < 0:
            raise InvalidValueError(f"frame index k must be >= 0, got {k}")
        cam = self.camera
        while self._jitter.shape[0] <= k:
            n0 = self._jitter.shape[0]
            n = max(64, n0)
            rho, sd = cam.jitter_corr, cam.jitter_px
            eps = self._jit_rng.standard_normal((n, 2)) * sd * math.sqrt(1 - rho * rho)
            out = np.empty((n, 2))
            prev = self._jitter[-1] if n0 else self._jit_rng.standard_normal(2) * sd
            for i in range(n):
                prev = rho * prev + eps[i]
                out[i] = prev
            self._jitter = np.concatenate([self._jitter, out])
        return float(self._jitter[k, 0]), float(self._jitter[k, 1])

    def own_shift_px(self, d_yaw_rad: float, d_pitch_rad: float) -> tuple[float, float]:
        """Background shift (dx, dy) in pixels for a change of the own camera's yaw and pitch.

        A camera turning right (positive yaw) sees the background move left; pitching up (positive
        pitch) it sees it move down: ``dx = -f tan(Δψ)``, ``dy = f tan(Δθ)``. Pass the result as
        ``own_shift_px`` to :meth:`frame`; the intruder's position must be given in the turned camera frame.
        """
        f = self.camera.f_px
        return (-f * math.tan(d_yaw_rad), f * math.tan(d_pitch_rad))

    def background_shift(self, k: int, own_shift_px: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
        """Total background shift at frame ``k``: jitter + cloud drift + the caller's own-attitude shift."""
        jx, jy = self.jitter(k)
        dx = jx + k * self.scene.clouds.drift_px_per_frame[0] + own_shift_px[0]
        dy = jy + k * self.scene.clouds.drift_px_per_frame[1] + own_shift_px[1]
        if max(abs(dx), abs(dy)) > self.scene.max_shift_px:
            raise InvalidValueError(
                f"background shift ({dx:.1f}, {dy:.1f}) px at frame {k} exceeds max_shift_px="
                f"{self.scene.max_shift_px}; raise SceneConfig.max_shift_px"
            )
        return dx, dy

    # -- geometry ---------------------------------------------------------------------------------------
    def project_intruder(
        self, intruder_position: np.ndarray, intruder_attitude: np.ndarray | None = None
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """Project the intruder's vertex set: (per-part 2-D points, all vertices in the camera frame)."""
        pos = np.asarray(intruder_position, dtype=np.float64).reshape(3)
        rot = (
            head_on_attitude()
            if intruder_attitude is None
            else np.asarray(intruder_attitude, dtype=np.float64)
        )
        if rot.shape != (3, 3):
            raise ShapeError(f"intruder_attitude must be a 3×3 rotation matrix, got shape {rot.shape}")
        f = self.camera.f_px
        cx, cy = self.camera.principal_point
        parts2d = []
        allv = []
        for part in self.aircraft.parts:
            v = part @ rot.T + pos
            allv.append(v)
            parts2d.append(_project(v, f, cx, cy))
        return parts2d, np.concatenate(allv)

    # -- rendering -------------------------------------------------------------------------------------
    def radiance(
        self,
        k: int,
        intruder_position: tuple[float, float, float] | np.ndarray | None = None,
        *,
        intruder_attitude: np.ndarray | None = None,
        own_shift_px: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[np.ndarray, FrameTruth]:
        """The noise-free scene radiance at frame ``k`` (float32) and its truth (see :meth:`frame`)."""
        cam = self.camera
        h, w = cam.height, cam.width
        dx, dy = self.background_shift(k, own_shift_px)
        img = self.background.crop((dx, dy), (h, w))
        if intruder_position is None:
            return img, FrameTruth(frame=k, present=False)
        pos = np.asarray(intruder_position, dtype=np.float64).reshape(-1)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise InvalidValueError(
                f"intruder_position must be 3 finite numbers (metres), got {intruder_position!r}"
            )
        if pos[2] <= 1.0:
            return img, FrameTruth(frame=k, present=False)
        parts2d, allv = self.project_intruder(pos, intruder_attitude)
        if np.any(allv[:, 2] <= 0.5):
            return img, FrameTruth(frame=k, present=False)
        jx, jy = self.jitter(k)
        # camera jitter/own rotation move the intruder with the background
        shift = np.array(
            [
                dx - k * self.scene.clouds.drift_px_per_frame[0],
                dy - k * self.scene.clouds.drift_px_per_frame[1],
            ]
        )
        parts2d = [p + shift for p in parts2d]
        pts = np.concatenate(parts2d)
        umin, vmin = pts.min(axis=0)
        umax, vmax = pts.max(axis=0)
        rng_m = float(np.linalg.norm(pos))
        trans = float(koschmieder_transmission(rng_m, self.scene.visibility_m))
        bw, bh = float(umax - umin), float(vmax - vmin)
        pad = int(math.ceil(4 * cam.psf_sigma_px)) + 2
        c0, c1 = int(math.floor(umin + 0.5)) - pad, int(math.floor(umax + 0.5)) + pad + 1
        r0, r1 = int(math.floor(vmin + 0.5)) - pad, int(math.floor(vmax + 0.5)) + pad + 1
        if c1 <= 0 or r1 <= 0 or c0 >= w or r0 >= h:
            return img, FrameTruth(frame=k, present=False)
        # cap the patch so a target close to the camera stays affordable
        if (c1 - c0) * (r1 - r0) > 512 * 512:
            raise InvalidValueError(f"intruder too close: projected size {bw:.0f}×{bh:.0f} px")
        # Supersampling: fine enough that the thinnest part (a wing seen edge-on) spans a few sub-pixels.
        thin = min(_thickness(p) for p in parts2d)
        s = 4 * int(min(12, max(self._supersample // 4, math.ceil(0.75 / max(thin, 1e-6)))))
        while s > 2 and (c1 - c0) * (r1 - r0) * s * s > 2_000_000:
            s //= 2
        cov_f = _rasterise(parts2d, r0, c0, r1 - r0, c1 - c0, s)
        area = float(cov_f.sum()) / (s * s)
        if area > 0:
            # centroid on the supersampled grid (sub-pixel j of pixel c has its centre at c - 0.5 + (j + 0.5)/s)
            rows_ss = r0 - 0.5 + (np.arange(cov_f.shape[0]) + 0.5) / s
            cols_ss = c0 - 0.5 + (np.arange(cov_f.shape[1]) + 0.5) / s
            tot = float(cov_f.sum())
            cxm = float(cov_f.sum(axis=0) @ cols_ss / tot)
            cym = float(cov_f.sum(axis=1) @ rows_ss / tot)
        else:  # thinner than the supersampling: fall back to the projected vertex centroid
            cxm, cym = float(pts[:, 0].mean()), float(pts[:, 1].mean())
        # optics: Gaussian PSF applied on a 4× grid (box-integrated from the fine one, which keeps the
        # centroid and the area exactly), then integrated over each pixel
        s2 = 4 if s % 4 == 0 else 1
        q = s // s2
        mid = cov_f.reshape((r1 - r0) * s2, q, (c1 - c0) * s2, q).mean(axis=(1, 3))
        if cam.psf_sigma_px > 0:
            mid = cv2.GaussianBlur(mid, (0, 0), cam.psf_sigma_px * s2, borderType=cv2.BORDER_CONSTANT)
        cov = mid.reshape(r1 - r0, s2, c1 - c0, s2).mean(axis=(1, 3))
        # clip patch to the image
        ir0, ir1, ic0, ic1 = max(r0, 0), min(r1, h), max(c0, 0), min(c1, w)
        a = cov[ir0 - r0 : ir1 - r0, ic0 - c0 : ic1 - c0]
        bg = img[ir0:ir1, ic0:ic1]
        # Koschmieder: apparent radiance L0·t + L_air·(1 - t), with the air light equal to the local sky.
        img[ir0:ir1, ic0:ic1] = bg + a * trans * (self.scene.intruder_radiance - bg)
        inside = 0 <= cxm <= w - 1 and 0 <= cym <= h - 1
        truth = FrameTruth(
            frame=k,
            present=bool(inside),
            x=cxm,
            y=cym,
            w=bw,
            h=bh,
            range_m=rng_m,
            size_px=max(bw, bh),
            area_px=area,
            transmission=trans,
        )
        return img, truth

    def expose(self, radiance: np.ndarray, k: int) -> np.ndarray:
        """Turn radiance into a quantised image: shot noise (Poisson, Gaussian approximation) + read noise."""
        cam = self.camera
        rng = np.random.default_rng([self.scene.seed, 3, k])
        e = np.clip(radiance, 0.0, None) * np.float32(cam.exposure_electrons)
        sd = np.sqrt(e + np.float32(cam.read_noise_electrons**2))
        e = e + sd * rng.standard_normal(e.shape, dtype=np.float32)
        dn = e * np.float32(cam.white_level / cam.exposure_electrons)
        np.clip(dn, 0, cam.white_level, out=dn)
        np.rint(dn, out=dn)
        return dn.astype(np.uint8 if cam.bit_depth == 8 else np.uint16)

    def frame(
        self,
        k: int,
        intruder_position: tuple[float, float, float] | np.ndarray | None = None,
        *,
        intruder_attitude: np.ndarray | None = None,
        own_shift_px: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[np.ndarray, FrameTruth]:
        """Render frame ``k``.

        Parameters
        ----------
        k : int
            Frame index (selects jitter, drift and the noise draw; frames are reproducible per seed).
        intruder_position : (3,) array or None
            Intruder position in the camera frame (X right, Y down, Z along the boresight), metres.
            None: no intruder in the frame.
        intruder_attitude : (3, 3) array or None
            Rotation body → camera of the intruder (default: flying straight at the camera).
        own_shift_px : (dx, dy)
            Extra background shift from the own aircraft's attitude change (``f · angle``), pixels.

        Returns
        -------
        image : ndarray of uint8 or uint16, shape (height, width)
        truth : FrameTruth
        """
        rad, truth = self.radiance(
            k, intruder_position, intruder_attitude=intruder_attitude, own_shift_px=own_shift_px
        )
        return self.expose(rad, k), truth

    def sky_mask(self, k: int, own_shift_px: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Ground-truth sky region (True = sky) of frame ``k``."""
        dx, dy = self.background_shift(k, own_shift_px)
        return self.background.crop((dx, dy), (self.camera.height, self.camera.width), mask=True)
