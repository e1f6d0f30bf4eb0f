"""The real-video front end (``DetectorConfig(profile="real")``, the default).

One frame goes through, in order (each stage its own module; docs/detection.md §"Real-video profile"):

1. morphology of seed 000 Section II-A (Rust core, unchanged): ``y`` = bottom-/top-hat;
2. noise normalisation (:mod:`.evidence`): ``z = y / local level`` — CFAR-like, scene-independent;
3. camera motion (:mod:`.motion`): the scene's shift ``(dy, dx)`` since the previous frame, measured on
   the ground band of the mask where there is one (``motion='ground'``);
3a. defective sensor pixels (:mod:`.defects`): an isolated one-pixel spike of ``z`` that stays on the
   same pixel for ``defect_frames`` frames while the scene moves against the image is a stuck or hot
   pixel, and its evidence is replaced by its neighbours' maximum (before the background learns it);
4. persistent-clutter suppression (:mod:`.clutter`): ``e = max(z − B, 0)`` against a background that
   moves with the scene, its whole-pixel shift refined against the frame (:mod:`.registration`);
4a. ground-anchored vertical structure (:mod:`.poles`): ``e = 0`` on and around the vertical lines of
   ``z`` that reach the ground (mast, pole and lamp-post tops); the background still learns ``z``;
5. bounded likelihood (:mod:`.evidence`): ``b = exp(κ·clip(e − e₀, 0, e_max))``;
6. the HMM filter of eqs. (1)–(2) (Rust core, unchanged), full 3×3 patch, run for the motion
   hypotheses of ``config.bank``: the *scene* filter (default) has its posterior moved with the camera
   motion before each prediction (``HmmFilter.shift``), so a target still in the world — one on a
   collision course seen by a camera that turns with its aircraft — stays on its pixel; the optional
   *image* filter is not moved (a target the camera follows). With both, the rules take the max over
   the bank, as seed 000's ref. [12] does over its velocity bank (measured on the dev set: the image
   hypothesis also follows dust and overlays the camera carries, and costs detections);
7. the rules: Greedy 1 (eq. (8)) and Greedy 2 (eq. (9)) at the scale of a ``(2·pool+1)²`` window of the
   posterior (a real aircraft spreads over its extent), ISD (−log10 X̂^{N+1}) unchanged, and the
   single-frame baseline on the same evidence ``e`` (so it is a fair comparison: does the temporal
   filter add anything over the frame's own evidence?);
8. M-of-N confirmation (:mod:`.confirm`), per rule (``config.confirm``; by default none for Greedy 1
   and 2, whose statistic is already the filtered posterior at their peak, and 2 of 3 for the ISD and
   the baseline): the statistic reported and thresholded is the confirmed statistic, so the
   declaration frame is the confirmation frame.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from .. import _core
from .clutter import ClutterBackground
from .confirm import Confirmation
from .defects import DefectivePixels
from .evidence import add_coarse_evidence, bounded_likelihood, normalised_evidence
from .motion import PhaseCorrelationMotion, ground_band
from .noise import NoiseGate
from .poles import GroundPoles

if TYPE_CHECKING:
    from .config import DetectorConfig

__all__ = ["RealVideoFrontEnd", "STAT_RULES"]

#: the rules whose statistics are confirmed, in FrameResult order
STAT_RULES = ("greedy1", "greedy2", "isd_log10", "baseline")
#: the lowest value of each statistic: the confirmed statistic of a frame not (yet) confirmed
#: (Greedy 1 and the ISD ≥ 0; Greedy 2's ζ = P − Σ neighbours ≥ −1 since the masses sum to ≤ 1; e ≥ 0)
STAT_FLOOR = {"greedy1": 0.0, "greedy2": -1.0, "isd_log10": 0.0, "baseline": 0.0}


class RealVideoFrontEnd:
    """Stateful per-frame pipeline of the real-video profile over ``(H, W)`` frames."""

    def __init__(self, shape: tuple[int, int], cfg: DetectorConfig, *, reference: bool = False) -> None:
        """``reference=True`` runs the stages one by one as they were first written (separate
        clutter, mask, likelihood and argmax passes, two FFTs a frame): the reference the fused
        path of :meth:`step` is tested against, bit for bit (tests/test_realvideo_speed.py)."""
        h, w = shape
        self.reference = bool(reference)
        self.shape = (h, w)
        self.cfg = cfg
        patches = cfg.patches()
        kw: dict[str, Any] = dict(
            patches=patches, p_enter=float(cfg.p_enter), p_exit=float(cfg.p_exit), scale=1.0
        )
        kw["mask"] = cfg.mask
        kw["search_mask"] = cfg.search_mask
        hyps = {"both": ("scene", "image"), "scene": ("scene",), "image": ("image",)}[cfg.bank]
        if cfg.motion == "off":
            hyps = ("image",)  # without a motion estimate the two hypotheses coincide
        self.hypotheses = hyps
        self.filters = [_core.HmmFilter(h, w, **kw) for _ in hyps]
        band = ground_band(cfg.mask) if cfg.motion == "ground" else None
        self.motion = (
            PhaseCorrelationMotion(first_row=band, reuse_spectrum=not self.reference)
            if cfg.motion in ("ground", "phase")
            else None
        )
        self.clutter = (
            ClutterBackground(
                shape,
                alpha=cfg.clutter_alpha,
                radius=cfg.clutter_radius,
                mode=cfg.clutter_mode,
                # registered on the ground band only: in a sky-only frame the most prominent
                # structure the registration could follow is the target itself
                register=cfg.clutter_register if band is not None else 0,
                first_row=band or 0,
            )
            if cfg.clutter_alpha
            else None
        )
        # stuck / hot pixels: only with a motion estimate (a still camera leaves them to the background)
        self.defects = (
            DefectivePixels(
                shape, frames=cfg.defect_frames, motion=cfg.defect_motion, contrast=cfg.defect_contrast
            )
            if cfg.defect_frames is not None and cfg.motion != "off"
            else None
        )
        # mast, pole and lamp-post tops: vertical lines of the evidence that reach the ground (the
        # pixels outside the mask, and the frame's bottom rows)
        self.poles = (
            GroundPoles(
                shape,
                None if cfg.mask is None else ~np.asarray(cfg.mask, dtype=bool),
                length=cfg.pole_length,
                level=cfg.pole_level,
                radius=cfg.pole_radius,
            )
            if cfg.pole_length is not None
            else None
        )
        # the white noise of the frames: the coarse evidence scales while it is high (module noise).
        # Only the factors that leave the frame at least the structuring element's size: the gate is
        # the detector's own choice and must not refuse a small frame that `scales` would not.
        kh, kw = _core.structuring_element(cfg.se).shape
        self._noise_scales = tuple(f for f in cfg.noise_scales if h // f >= kh and w // f >= kw)
        self.noise = NoiseGate(cfg.noise_gate if len(self._noise_scales) > 1 else None)
        self.confirm = {
            r: Confirmation(*cfg.confirm[r], radius=cfg.confirm_radius, floor=STAT_FLOOR[r])
            for r in STAT_RULES
        }
        searched = cfg.search_mask if cfg.search_mask is not None else cfg.mask
        self._searched = None if searched is None else np.ascontiguousarray(searched, dtype=bool)
        self._pool_k = 2 * cfg.pool + 1 if cfg.pool else 0
        if self._pool_k:
            # the 3×3 block kernel of eq. (9) at the window's scale: ones at offsets 0, ±k
            k = self._pool_k
            self._ring = np.zeros((2 * k + 1, 2 * k + 1), np.float32)
            self._ring[::k, ::k] = 1.0
        self._evmask = None if cfg.mask is None else cfg.mask.astype(np.float32)
        self._mask = None if cfg.mask is None else np.ascontiguousarray(cfg.mask, dtype=bool)
        self.hat = np.zeros(shape, dtype=np.float32)
        self.evidence = np.zeros(shape, dtype=np.float32)
        self.last_motion = (0.0, 0.0)
        self._buffers: dict[str, np.ndarray] = {}

    def reset(self) -> None:
        for f in self.filters:
            f.reset()
        if self.motion is not None:
            self.motion.reset()
        if self.clutter is not None:
            self.clutter.reset()
        if self.defects is not None:
            self.defects.reset()
        self.noise.reset()
        for c in self.confirm.values():
            c.reset()
        self.hat = np.zeros(self.shape, dtype=np.float32)
        self.evidence = np.zeros(self.shape, dtype=np.float32)
        self.last_motion = (0.0, 0.0)

    def step(self, frame: np.ndarray, motion: tuple[float, float] | None = None) -> dict[str, Any]:
        """Process one validated frame. ``motion`` = an externally known scene shift ``(dy, dx)``
        (e.g. from the autopilot's attitude) instead of the image estimate. Returns the raw and
        confirmed statistics and peaks.

        The clutter update, evidence mask, bounded likelihood and the baseline's maximum run as one
        Rust pass (``_core.clutter_evidence``), the masked maxima without ``np.where`` copies
        (``_core.argmax_masked``), and a posterior already copied for the pooled rules is reused
        for the ISD peak: the numbers of the stage-by-stage reference, bit for bit."""
        if self.reference:
            return self._step_reference(frame, motion)
        cfg = self.cfg
        hat = _core.morphology(frame, se=cfg.se, polarity=cfg.polarity)
        # z and y never leave the step (e does: self.evidence), so they are written into buffers
        # kept from frame to frame
        zbuf = self._buffer("z") if self.clutter is not None else None
        z = normalised_evidence(hat, box=cfg.norm_box, floor_fraction=cfg.norm_floor, out=zbuf)
        self._add_coarse(z, frame)
        dy, dx = self._motion(frame, motion)
        if self.defects is not None:
            self.defects.update(z, *self._scene_shift(dy, dx))
        lik = dict(kappa=cfg.kappa, cap=cfg.evidence_cap, floor=cfg.evidence_floor)
        zone = self.poles.zone(z) if self.poles is not None else None
        if self.clutter is not None:
            e, y, base_raw = self.clutter.update_evidence(
                z,
                dy,
                dx,
                mask=self._mask,
                search_mask=self._searched,
                y_out=self._buffer("y"),
                _checked=True,
                **lik,
            )
            if zone is not None:
                # e = 0 has the likelihood b = 1, y = b − 1 = 0 exactly: the reference's values
                np.copyto(e, np.float32(0.0), where=zone)
                np.copyto(y, np.float32(0.0), where=zone)
                if zone[base_raw[1]]:
                    base_raw = _core.argmax_masked(e, self._searched)
        else:
            e = z if self._evmask is None else z * self._evmask
            if zone is not None:
                np.copyto(e, np.float32(0.0), where=zone)
            y = bounded_likelihood(e, **lik)
            base_raw = _core.argmax_masked(e, self._searched)
        best1, best2, best_out, post = self._filters(y, dy, dx)
        _v, isd_peak = _core.argmax_masked(post, self._searched)
        raw = {
            "greedy1": (float(best1[0]), tuple(best1[1])),
            "greedy2": (float(best2[0]), tuple(best2[1])),
            "isd_log10": (float(best_out[0]), (int(isd_peak[0]), int(isd_peak[1]))),
            "baseline": (float(base_raw[0]), (int(base_raw[1][0]), int(base_raw[1][1]))),
        }
        confirmed = {r: (self.confirm[r].update(s, pk, dy, dx), pk) for r, (s, pk) in raw.items()}
        self.hat = hat
        self.evidence = e
        self.last_motion = (dy, dx)
        return {"raw": raw, "confirmed": confirmed, "motion": (dy, dx), "noise": self._noise_state()}

    def _scene_shift(self, dy: float, dx: float) -> tuple[float, float]:
        """How far the scene moved against the image, for :mod:`.defects`: the clutter background's
        whole-pixel shift of the previous frame (motion and registration: the displacement that leaves
        a stuck pixel unexplained by the background), else this frame's motion estimate."""
        if self.clutter is not None:
            iy, ix = self.clutter.last_shift
            return float(iy), float(ix)
        return dy, dx

    def _noise_state(self) -> dict[str, Any]:
        """The noise gate's running estimate (grey-level steps) and state; both None with the gate off."""
        sigma = self.noise.sigma
        return {"sigma": sigma, "coarse": None if sigma is None else self.noise.open}

    def _add_coarse(self, z: np.ndarray, frame: np.ndarray) -> None:
        """Raise ``z`` to the evidence at the coarser scales: ``noise_scales`` (those that fit the
        frame) while the noise gate is open for this frame, else ``scales`` (nothing to do for ``(1,)``)."""
        cfg = self.cfg
        scales = self._noise_scales if self.noise.update(frame) else cfg.scales
        if len(scales) > 1:
            add_coarse_evidence(
                z,
                frame,
                scales=scales,
                se=cfg.se,
                polarity=cfg.polarity,
                box=cfg.norm_box,
                floor_fraction=cfg.norm_floor,
            )

    def _buffer(self, name: str) -> np.ndarray:
        """A float32 frame-sized scratch array of the fast path, kept between frames."""
        b = self._buffers.get(name)
        if b is None:
            b = self._buffers[name] = np.empty(self.shape, np.float32)
        return b

    def _motion(self, frame: np.ndarray, motion: tuple[float, float] | None) -> tuple[float, float]:
        if motion is not None:
            if self.motion is not None:
                self.motion.update(frame)  # keep its reference frame current
            return float(motion[0]), float(motion[1])
        if self.motion is not None:
            dy, dx, _ok = self.motion.update(frame)
            return dy, dx
        return 0.0, 0.0

    def _filters(
        self, y: np.ndarray, dy: float, dx: float
    ) -> tuple[tuple[float, Any], tuple[float, Any], tuple[float, tuple[int, int]], np.ndarray]:
        """Shift, step and rules of every filter of the bank: the best Greedy 1, Greedy 2 and ISD
        and the posterior of the ISD's filter."""
        best1: tuple[float, Any] = (-math.inf, (0, 0))
        best2: tuple[float, Any] = (-math.inf, (0, 0))
        best_out = (0.0, (0, 0))
        best_post: np.ndarray | None = None  # the posterior of the ISD's filter, if copied already
        for i, (hyp, flt) in enumerate(zip(self.hypotheses, self.filters, strict=True)):
            if hyp == "scene" and (dy != 0.0 or dx != 0.0):
                flt.shift(dy, dx)
            for j, (g1, p1, g2, p2, ln_out) in enumerate(flt.step(y)):
                post_ij = None
                if self._pool_k:
                    post_ij = flt.posterior(j, out=self._buffer(f"post{i}.{j}"))
                    (g1, p1), (g2, p2) = self._pooled_rules(post_ij)
                if g1 > best1[0]:
                    best1 = (g1, p1)
                if g2 > best2[0]:
                    best2 = (g2, p2)
                isd = -ln_out / math.log(10.0)
                if (i, j) == (0, 0) or isd > best_out[0]:
                    best_out = (isd, (i, j))
                    best_post = post_ij
        post = best_post if best_post is not None else self.filters[best_out[1][0]].posterior(best_out[1][1])
        return best1, best2, best_out, post

    def _step_reference(self, frame: np.ndarray, motion: tuple[float, float] | None) -> dict[str, Any]:
        """:meth:`step` stage by stage, as first written (``reference=True``)."""
        cfg = self.cfg
        hat = _core.morphology(frame, se=cfg.se, polarity=cfg.polarity)
        z = normalised_evidence(hat, box=cfg.norm_box, floor_fraction=cfg.norm_floor)
        self._add_coarse(z, frame)
        if motion is not None:
            dy, dx = float(motion[0]), float(motion[1])
            if self.motion is not None:
                self.motion.update(frame)  # keep its reference frame current
        elif self.motion is not None:
            dy, dx, _ok = self.motion.update(frame)
        else:
            dy = dx = 0.0
        if self.defects is not None:
            z = self.defects.update(z, *self._scene_shift(dy, dx))
        e = self.clutter.update(z, dy, dx, _checked=True) if self.clutter is not None else z.copy()
        if self._evmask is not None:
            e = e * self._evmask
        if self.poles is not None:
            self.poles.apply(e, z)
        y = bounded_likelihood(e, kappa=cfg.kappa, cap=cfg.evidence_cap, floor=cfg.evidence_floor)
        best1 = (-math.inf, (0, 0))
        best2 = (-math.inf, (0, 0))
        best_out = (0.0, (0, 0))
        for i, (hyp, flt) in enumerate(zip(self.hypotheses, self.filters, strict=True)):
            if hyp == "scene" and (dy != 0.0 or dx != 0.0):
                flt.shift(dy, dx)
            for j, (g1, p1, g2, p2, ln_out) in enumerate(flt.step(y)):
                if self._pool_k:
                    (g1, p1), (g2, p2) = self._pooled_rules(flt.posterior(j))
                if g1 > best1[0]:
                    best1 = (g1, p1)
                if g2 > best2[0]:
                    best2 = (g2, p2)
                isd = -ln_out / math.log(10.0)
                if (i, j) == (0, 0) or isd > best_out[0]:
                    best_out = (isd, (i, j))
        # the ISD peak: the MAP pixel of the filter that gives the statistic
        post = self.filters[best_out[1][0]].posterior(best_out[1][1])
        if self._searched is not None:
            post = np.where(self._searched, post, -1.0)
        ip = int(np.argmax(post))
        isd_peak = divmod(ip, self.shape[1])
        em = e if self._searched is None else np.where(self._searched, e, -np.inf)
        ib = int(np.argmax(em))
        base = (float(em.flat[ib]), divmod(ib, self.shape[1]))
        raw = {
            "greedy1": (float(best1[0]), tuple(best1[1])),
            "greedy2": (float(best2[0]), tuple(best2[1])),
            "isd_log10": (float(best_out[0]), isd_peak),
            "baseline": base,
        }
        confirmed = {r: (self.confirm[r].update(s, pk, dy, dx), pk) for r, (s, pk) in raw.items()}
        self.hat = hat
        self.evidence = e
        self.last_motion = (dy, dx)
        return {"raw": raw, "confirmed": confirmed, "motion": (dy, dx), "noise": self._noise_state()}

    @property
    def n_filters(self) -> int:
        return len(self.filters) * self.filters[0].n_filters

    def _pooled_rules(
        self, post: np.ndarray
    ) -> tuple[tuple[float, tuple[int, int]], tuple[float, tuple[int, int]]]:
        """Greedy 1 and Greedy 2 at the scale of the pooling window ``W`` ((2p+1)², zero outside the
        image): eq. (8) on the pooled posterior ``P(i) = Σ_{j∈W(i)} X̂^j`` — the probability that the
        target lies within the window around pixel i — and eq. (9) on the same blocks,
        ``ζ(i) = P(i) − Σ_{8 neighbouring windows} P`` (the neighbours one window width away), so a
        target of the window's size is as compact to eq. (9) as a one-pixel target is to the paper's."""
        (g1, p1), (g2, p2) = _core.pooled_rules(post, self._pool_k // 2, self._searched)
        return (g1, self._refine(post, p1)), (g2, self._refine(post, p2))

    def _refine(self, post: np.ndarray, peak: tuple[int, int]) -> tuple[int, int]:
        """The pixel of largest posterior inside the winning window: the window sum is flat over the
        positions whose window still holds the whole target, and its first maximum (row-major) would
        sit up to ``pool`` px above-left of it."""
        r, c = int(peak[0]), int(peak[1])
        p = self._pool_k // 2
        r0, c0 = max(r - p, 0), max(c - p, 0)
        win = post[r0 : r + p + 1, c0 : c + p + 1]
        if self._searched is not None:
            win = np.where(self._searched[r0 : r + p + 1, c0 : c + p + 1], win, -1.0)
        i = int(np.argmax(win))
        return r0 + i // win.shape[1], c0 + i % win.shape[1]

    def _pooled_rules_reference(
        self, post: np.ndarray
    ) -> tuple[tuple[float, tuple[int, int]], tuple[float, tuple[int, int]]]:
        """OpenCV version of :meth:`_pooled_rules` (the Rust kernel ``_core.pooled_rules`` is tested
        against it)."""
        k = self._pool_k
        pooled = cv2.boxFilter(post, -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT)
        ring = cv2.filter2D(pooled, -1, self._ring, borderType=cv2.BORDER_CONSTANT)
        zeta = 2.0 * pooled - ring
        if self._searched is not None:
            pooled = np.where(self._searched, pooled, -np.inf)
            zeta = np.where(self._searched, zeta, -np.inf)
        i1 = int(np.argmax(pooled))
        i2 = int(np.argmax(zeta))
        w = self.shape[1]
        p1, p2 = divmod(i1, w), divmod(i2, w)
        return (float(pooled.flat[i1]), self._refine(post, p1)), (
            float(zeta.flat[i2]),
            self._refine(post, p2),
        )

    def posterior(self, index: int) -> np.ndarray:
        """Filter ``index`` of the bank: motion hypotheses outer, patches inner."""
        per = self.filters[0].n_filters
        return self.filters[index // per].posterior(index % per)

    def log_out_min(self) -> float:
        return min(f.log_out(j) for f in self.filters for j in range(f.n_filters))
