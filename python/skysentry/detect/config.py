"""Configuration of the detection front end (a frozen dataclass that round-trips through JSON)."""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .._io import atomic_open, read_json
from ..errors import DtypeError, InputError, InvalidValueError, ShapeError
from .defects import check_defects
from .poles import check_poles

__all__ = [
    "BANKS",
    "CONFIRM_RULES",
    "DEFAULT_CONFIRM",
    "DEFAULT_THRESHOLDS",
    "MOTIONS",
    "PROFILES",
    "FULL_PATCH",
    "PAPER_PATCH",
    "POLARITIES",
    "RULES",
    "DetectorConfig",
    "PatchSpec",
    "named_patch_weights",
    "resolve_patches",
]

#: Detector profiles: ``'real'`` (the default: the real-video front end of docs/detection.md) and
#: ``'paper'`` (seed 000 exactly: b = s·y + 1 on the raw morphology, a still camera).
PROFILES = ("real", "paper")
#: Camera-motion estimation of the real-video profile.
MOTIONS = ("ground", "phase", "off")
#: Motion hypotheses of the real-video filter bank.
BANKS = ("both", "scene", "image")
#: Valid polarities of the morphological pre-processing.
POLARITIES = ("dark", "bright", "both")
#: The real profile's confirmed statistics (keys of ``DetectorConfig.confirm``; ``'isd'`` is accepted for
#: ``'isd_log10'``).
CONFIRM_RULES = ("greedy1", "greedy2", "isd_log10", "baseline")
#: Default M-of-N confirmation per rule (session 9, docs/evaluation.md "Confirmation"): Greedy 1 and 2
#: read the filtered posterior at their own peak window, which is already a temporal filter of that
#: position — confirming it again only asks a flickering target for a second frame above the line
#: (Greedy 1 107 → 102 of 131 with 2 of 3); the ISD's value says nothing about where the mass is and
#: the single-frame baseline has no memory, so for them 2 of 3 adds the missing position check
#: (ISD 57 → 83, baseline 10 → 58). Read-only; a configuration holds its own copy.
DEFAULT_CONFIRM: Mapping[str, tuple[int, int]] = MappingProxyType(
    {"greedy1": (1, 1), "greedy2": (1, 1), "isd_log10": (2, 3), "baseline": (2, 3)}
)
#: Rule names (thresholds keys): eq. (8), eq. (9), ISD on 1 − X̂^{N+1}, ISD on −log10 X̂^{N+1}, and the
#: real-video profile's single-frame rule on the evidence the filter sees (``baseline``, noise levels;
#: confirmed as :data:`DEFAULT_CONFIRM` says: docs/evaluation.md, "Fused alarm").
RULES = ("greedy1", "greedy2", "isd", "isd_log10", "baseline")
#: The paper's Fig. 3 patch: stay, left, right and the three pixels above (row −1 = up), equal weights.
PAPER_PATCH: tuple[tuple[int, int], ...] = ((0, 0), (0, -1), (0, 1), (-1, -1), (-1, 0), (-1, 1))
#: The full 3×3 neighbourhood.
FULL_PATCH: tuple[tuple[int, int], ...] = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1))
#: Largest patch offset (rows or columns), as the core's ``hmm::MAX_PATCH_OFFSET``; checked here too,
#: before the core converts to i64 (2**63 was an OverflowError, and -2**63 passed its ``abs()`` check).
MAX_PATCH_OFFSET = 64
#: Default thresholds, chosen on the built-in synthetic example (no declaration before the target
#: appears on seeds 1, 2, 4 and 5 of :func:`skysentry.detect.synthetic.make_sequence`); tune them per camera.
DEFAULT_THRESHOLDS: Mapping[str, float] = {"greedy1": 0.3, "greedy2": 0.05, "isd_log10": 2.5}
#: Range of each rule's statistic: a threshold outside it can never be crossed (or always is).
#: Greedy 1 is a probability (eq. (8)); Greedy 2's ζ = Σ ω x with ω = +1 at the centre and −1 around it
#: lies in [−1, 1] (eq. (9)); ISD's 1 − X̂^{N+1} in [0, 1]; −log10 X̂^{N+1} in [0, ∞).
THRESHOLD_RANGES: Mapping[str, tuple[float, float]] = {
    "greedy1": (0.0, 1.0),
    "greedy2": (-1.0, 1.0),
    "isd": (0.0, 1.0),
    "isd_log10": (0.0, math.inf),
    "baseline": (0.0, math.inf),
}
#: Largest float32: b = s·y + 1 must stay below it (or every statistic becomes NaN).
FLOAT32_MAX = float(np.finfo(np.float32).max)

#: A patch: ``'paper'``, ``'full'``, ``{"offsets": [[dr, dc], ...], "weights": [...]}`` (weights
#: optional: equal), or a list of those for a filter bank (a bank of one is a list of one).
PatchSpec = str | Mapping[str, Any] | Sequence[Any]

_SE_RE = re.compile(r"^(rect:\d+(x\d+)?|disk:\d+)$")


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _confirm_pair(v: Any, where: str) -> tuple[int, int]:
    try:
        m, n = (int(x) for x in v)
        if isinstance(v, str | bytes) or any(isinstance(x, bool) or float(x) != int(x) for x in v):
            raise ValueError
    except (TypeError, ValueError, OverflowError):  # OverflowError: int(inf)
        raise InvalidValueError(f"{where}: expected (M, N) integers, got {v!r}") from None
    if not 1 <= m <= n <= 1000:
        raise InvalidValueError(f"{where}: need 1 ≤ M ≤ N ≤ 1000, got ({m}, {n})")
    return m, n


def _mask_array(v: Any, name: str, dtype: Any = None) -> np.ndarray:
    """``v`` as an array; a ragged (non-rectangular) nesting is a :class:`ShapeError` naming ``name``
    (numpy's own ValueError said "inhomogeneous shape after 1 dimensions")."""
    try:
        return np.asarray(v, dtype=dtype)
    except (TypeError, ValueError):
        raise ShapeError(
            f"{name}: expected a non-empty 2-D array, got a ragged (non-rectangular) {type(v).__name__}"
        ) from None


def _normalise_confirm(v: Any) -> dict[str, tuple[int, int]]:
    """``DetectorConfig.confirm`` as the full ``{rule: (M, N)}`` mapping (see its docstring)."""
    if v is None:
        return dict(DEFAULT_CONFIRM)
    if isinstance(v, Mapping):
        out = dict(DEFAULT_CONFIRM)
        for key, pair in v.items():
            rule = "isd_log10" if key == "isd" else key
            if rule not in CONFIRM_RULES:
                raise InvalidValueError(
                    f"confirm: unknown rule {key!r} (expected one of {', '.join(CONFIRM_RULES)})"
                )
            out[rule] = _confirm_pair(pair, f"confirm[{key}]")
        return out
    pair = _confirm_pair(v, "confirm")
    return dict.fromkeys(CONFIRM_RULES, pair)


def real_thresholds(config: DetectorConfig | None = None) -> dict[str, float]:
    """The shipped thresholds of the real-video profile (package data ``detect/data/thresholds_real.json``,
    made by ``scripts/calibrate_defaults.sh``), mapped to detector rules. Given ``config``, only if the
    file was calibrated for that configuration (its fingerprint: every field but thresholds, masks
    and polarity); otherwise — or without a file — empty: no rule declares, because thresholds
    calibrated for other statistics mean nothing for these."""
    from .thresholds_file import detector_fingerprint, load_shipped_thresholds

    try:
        shipped = load_shipped_thresholds()
    except InputError:
        return {}
    if shipped is None:
        return {}
    if config is not None and json.loads(json.dumps(shipped.detector)) != detector_fingerprint(config):
        return {}
    return shipped.detector_thresholds()


def check_scale(scale: float, y_max: float, what: str) -> None:
    """Refuse a scale whose evidence ``b = scale·y_max + 1`` overflows float32 (``y_max``: the largest
    morphology output, e.g. 255 for uint8 frames, or a float frame's max − min)."""
    if scale * y_max + 1.0 > FLOAT32_MAX / 2:
        raise InvalidValueError(
            f"scale: {scale:g} × {y_max:g} ({what}) overflows float32 (b = s·y + 1 must stay below "
            f"{FLOAT32_MAX / 2:.3g}); use a smaller scale"
        )


def _check_path(path: Any) -> str | os.PathLike[str]:
    if not isinstance(path, str | os.PathLike):  # None was a TypeError from Path()
        raise InvalidValueError(f"path: expected a file path, got {type(path).__name__}")
    return path


def check_shape(shape: Any) -> tuple[int, int]:
    """A frame shape ``(H, W)``: two positive integers (numpy's too), else :class:`ShapeError`."""
    # integers only (numpy's too): int(inf) was an OverflowError, int(30.7) a silent 30
    try:
        vals = tuple(shape)
    except TypeError:
        raise ShapeError(f"shape: expected (height, width), got {shape!r}") from None
    if len(vals) != 2 or not all(isinstance(x, int | np.integer) and not isinstance(x, bool) for x in vals):
        raise ShapeError(f"shape: expected (height, width) as two integers, got {shape!r}")
    h, w = (int(x) for x in vals)
    if h < 1 or w < 1:
        raise ShapeError(f"shape: sizes must be positive, got {(h, w)}")
    return h, w


def named_patch_weights(offsets: Sequence[tuple[int, int]], p_stay: float | None) -> list[float]:
    """Weights of a named patch: ``p_stay`` on the stay offset (0, 0), the rest shared equally by the
    other offsets; ``None``: equal weights over the whole patch (1/6 each for Fig. 3)."""
    n = len(offsets)
    if p_stay is None or n == 1:
        return [1.0 / n] * n
    move = (1.0 - p_stay) / (n - 1)
    return [p_stay if o == (0, 0) else move for o in offsets]


def _check_p_stay(p_stay: Any) -> None:
    if p_stay is None:
        return
    if isinstance(p_stay, bool) or not isinstance(p_stay, int | float) or not (0.0 <= float(p_stay) <= 1.0):
        raise InvalidValueError(f"p_stay: must be a probability in [0, 1] or None, got {p_stay!r}")


def _one_patch(
    spec: Any, where: str, p_stay: float | None = None
) -> tuple[list[tuple[int, int]], list[float]]:
    if isinstance(spec, str):
        if spec == "paper":
            offs = list(PAPER_PATCH)
        elif spec == "full":
            offs = list(FULL_PATCH)
        else:
            raise InvalidValueError(
                f"{where}: unknown patch '{spec}' (expected 'paper', 'full' or offsets+weights)"
            )
        return offs, named_patch_weights(offs, p_stay)
    if not isinstance(spec, Mapping):
        raise InvalidValueError(
            f"{where}: expected 'paper', 'full' or {{'offsets': [[dr, dc], ...], 'weights': [...]}}"
        )
    if "offsets" not in spec or set(spec) - {"offsets", "weights"}:
        raise InvalidValueError(f"{where}: an explicit patch has keys 'offsets' and optional 'weights'")
    raw = spec["offsets"]
    weights = spec.get("weights")
    try:
        offs = [(int(o[0]), int(o[1])) for o in raw]
        if any(len(o) != 2 for o in raw) or any(
            float(o[0]) != int(o[0]) or float(o[1]) != int(o[1]) for o in raw
        ):
            raise ValueError
    except (TypeError, ValueError, IndexError, OverflowError):  # int(inf): OverflowError
        raise InvalidValueError(f"{where}: offsets must be a list of integer [dr, dc] pairs") from None
    if not offs:
        raise InvalidValueError(f"{where}: a patch needs at least one offset")
    if far := [o for o in offs if max(abs(o[0]), abs(o[1])) > MAX_PATCH_OFFSET]:
        raise InvalidValueError(f"{where}: offset {far[0]} exceeds ±{MAX_PATCH_OFFSET}")
    if len(set(offs)) != len(offs):
        raise InvalidValueError(f"{where}: duplicate offsets")
    if weights is None:
        w = [1.0 / len(offs)] * len(offs)
    else:
        try:
            w = [float(x) for x in weights]
        except (TypeError, ValueError):
            raise InvalidValueError(f"{where}: weights must be numbers") from None
        if len(w) != len(offs):
            raise InvalidValueError(f"{where}: {len(offs)} offsets but {len(w)} weights")
        if any(not math.isfinite(x) or x < 0 for x in w):
            raise InvalidValueError(f"{where}: weights must be finite and ≥ 0")
        if abs(sum(w) - 1.0) > 1e-9:
            raise InvalidValueError(f"{where}: patch weights must sum to 1, got {sum(w):.12g}")
    return offs, w


def resolve_patches(
    spec: PatchSpec, p_stay: float | None = None
) -> list[tuple[list[tuple[int, int]], list[float]]]:
    """Turn a patch spec into the list of ``(offsets, weights)`` of the filter bank (validated).

    ``p_stay`` sets the weights of the named patches (``'paper'``, ``'full'``) through
    :func:`named_patch_weights`; explicit patches keep their own weights.
    """
    _check_p_stay(p_stay)
    if isinstance(spec, str | Mapping):
        return [_one_patch(spec, "patch", p_stay)]
    if isinstance(spec, Sequence) and len(spec) > 0:
        return [_one_patch(p, f"patch[{i}]", p_stay) for i, p in enumerate(spec)]
    raise InvalidValueError(
        "patch: expected 'paper', 'full', {'offsets': ..., 'weights': ...} or a non-empty list of those"
    )


def _patch_to_json(spec: PatchSpec) -> Any:
    def one(p: Any) -> Any:
        if isinstance(p, str):
            return p
        offs, w = _one_patch(p, "patch")
        return {"offsets": [list(o) for o in offs], "weights": list(w)}

    if isinstance(spec, str | Mapping):
        return one(spec)
    return [one(p) for p in spec]


@dataclass(frozen=True, eq=False)
class DetectorConfig:
    """Configuration of :class:`skysentry.detect.Detector`.

    Two profiles share the morphology (Section II-A), the HMM filter (eqs. (1)–(2)) and the rules
    (eqs. (8), (9), ISD); docs/detection.md describes both.

    Parameters
    ----------
    profile
        ``'real'`` (default): the real-video front end — noise-normalised evidence, camera-motion
        compensation, a two-hypothesis filter bank, persistent-clutter suppression, a bounded
        likelihood and M-of-N confirmation (:mod:`skysentry.detect.realvideo`); the defaults are
        what a user in the field should fly with. ``'paper'``: seed 000 exactly (``b = s·y + 1`` on
        the raw morphology, a still camera, Fig. 3's patch), as reproduced on ``paper15``.
    polarity
        ``'dark'`` bottom-hat (the paper), ``'bright'`` top-hat, ``'both'`` their per-pixel max.
    se
        Structuring element: ``'rect:K'`` (K×K), ``'rect:RxC'`` (R rows × C columns), ``'disk:R'``.
        Default ``'rect:5'``: larger than the 1–10 pixel targets of interest at a few pixels across,
        small enough to keep cloud edges out of the hat (Lai et al., ref. [12], use 5×5 elements).
    patch
        Transition patch or a list of patches for a filter bank. Default (None): Fig. 3's patch for
        the paper profile, the full 3×3 neighbourhood for the real profile (a target can drift any
        way in a real image, and the camera motion is compensated separately).
    p_stay
        Weight of the stay transition (0, 0) in the named patches ``'paper'`` and ``'full'``: the
        probability that the target is on the same pixel in the next frame; the other offsets share
        ``1 − p_stay`` equally. Seed 000 draws the patch (Fig. 3) but gives no weights. Default 0.5:
        a target on a collision course is nearly still in the image (its line of sight hardly turns),
        so with residual jitter it moves ≲ 0.5 px per frame and stays on its pixel at least half the
        time; the filter is deliberately less sticky than the 0.8–0.9 such motion implies, so that it
        does not lock onto persistent clutter (sensitivity on ``paper15``: docs/evaluation.md). ``None``
        = equal weights (1/6 each for Fig. 3): the filter then spreads 5/6 of each pixel's mass to its
        neighbours every frame and Greedy 2's ζ is negative on almost every target. Explicit patches
        keep their own weights. Default ``'auto'``: 0.5 for the paper profile, equal weights for the
        real profile (whose evidence is bounded and normalised, so the filter needs no stickiness).
    p_enter
        Probability per frame that the out-of-image state enters the image (uniform over pixels).
        Default 0.01: emergence expected within ~100 frames.
    p_exit
        Probability per frame that a pixel state leaves the image. Default 0.01: a target dwells
        ~100 frames (Fig. 5's aircraft is visible for 120), and the out-of-image state never locks out
        (its floor ≈ p_exit / E[b] lets the filter recover from clutter).
    scale
        ``s`` in ``b = s·y + 1`` (y in grey levels); 1 is the paper. Use ``1/256`` for 16-bit video to
        keep the 8-bit scale. Paper profile only (the real profile's evidence is scale-free).
    thresholds
        Rule → threshold ``h`` for ``'greedy1'``, ``'greedy2'``, ``'isd'`` (on ``1 − X̂^{N+1}``) and
        ``'isd_log10'`` (on ``−log10 X̂^{N+1}``), and in the real profile ``'baseline'``, the
        single-frame rule on the evidence the filter sees (noise levels); a missing rule never
        declares. Default (None): the paper profile's :data:`DEFAULT_THRESHOLDS`; the real profile's
        shipped calibration (:func:`real_thresholds`: every rule, the single-frame one included, so that
        the detector's alarm is the fused Greedy 1 ∨ single-frame of docs/evaluation.md). In the real
        profile they apply to the confirmed statistics.
    mask
        Optional boolean sky mask ``(H, W)``, ``True`` = sky: outside it ``b = 1`` (no evidence), and
        the maxima of Greedy 1 (eq. (8)) and Greedy 2 (eq. (9)), their peaks and hence the declarations
        and the ISD peak range over the sky pixels only. The HMM itself (eqs. (1)–(2)) still runs over
        every pixel. A mask must select at least one pixel.
    search_mask
        Optional boolean ``(H, W)`` region of the rule maxima (and so of the declarations) when it
        should differ from ``mask``; ``None`` = the maxima range over ``mask`` (or the whole image).
        Keeping evidence (``mask``) a few pixels beyond the searched region stops a feature cut by the
        region's edge from looking compact to eq. (9) — :func:`skysentry.evaluate` uses it for the
        border band (evidence from 2 px in, search from ``border`` px in).
    motion
        Real profile: the scene's shift between frames by phase correlation
        (:mod:`skysentry.detect.motion`) — ``'ground'`` (default) on the ground band of ``mask`` where
        the mask shows one (rows at the bottom mostly outside it: :func:`skysentry.detect.motion.ground_band`),
        else on the whole frame; ``'phase'`` always on the whole frame; ``'off'`` assumes a still
        camera. The ground band follows the rigid scene where the whole frame may follow drifting
        clouds (measured on the dev + real set: docs/evaluation.md).
    bank
        Real profile: motion hypotheses of the filter bank — ``'scene'`` (default: the filter's
        posterior is moved with the camera), ``'image'`` (not moved: a target the camera follows) or
        ``'both'`` (one of each, combined by max). Measured on the dev set (docs/evaluation.md): the
        image hypothesis also follows what the camera carries along — dust on the lens, overlays —
        and costs more detections than it adds, so the default is the scene filter alone.
    norm_box, norm_floor
        Real profile: the evidence ``z = hat / max(box mean over norm_box px, norm_floor · mean hat,
        1)`` (:func:`skysentry.detect.evidence.normalised_evidence`). Defaults 47 px (several times
        the largest target of interest, so a target hardly raises its own level) and 0.5.
    clutter_alpha
        Real profile: learning rate of the clutter background (:mod:`skysentry.detect.clutter`);
        None switches clutter suppression off. Default 0.05 (time constant 20 frames).
    clutter_radius
        Real profile: the background is dilated by this many pixels before it is subtracted, so a
        sharp static feature is cancelled despite a motion estimate off by up to that (default 1).
    clutter_register
        Real profile: radius (whole pixels) of the frame-to-background registration that refines the
        background's shift every frame (:mod:`skysentry.detect.registration`), on the ground band
        (``motion='ground'`` and a mask that has one); never on the sky, where the most prominent
        structure it could follow is the target itself (a slow target in a clean sky would be
        cancelled). 0 = off. Default 1: the integrated frame-to-frame motion drifts by about a pixel
        over the background's memory (measured on the dev + real set: docs/evaluation.md).
    kappa, evidence_cap, evidence_floor
        Real profile: the bounded likelihood ``b = exp(κ·clip(e − floor, 0, cap))``; defaults 0.5, 16
        (at most ``e^8`` ≈ 3000 per pixel and frame) and 3 (evidence within three local noise levels
        counts as none: see :func:`skysentry.detect.evidence.bounded_likelihood`). The cap sets the
        filter's ceiling: a track whose evidence reaches it every frame holds a window mass of about
        ``1 − p_exit·e^(−κ·cap)``, so every persistent target and every persistent clutter point end
        at the same value and the threshold is decided below that. Measured on the dev + real set
        (docs/evaluation.md, motion on the whole frame): cap 8 → Greedy 1 40 %, 16 → 44 %, 32 → 33 %
        (the window mass then rounds to 1 in float32; 33 % is for its exact log-odds) — 16 is the
        default.
    pool
        Real profile: Greedy 1 on the pooled posterior ``max_i Σ_{j∈W(i)} X̂^j`` over a
        ``(2p+1)×(2p+1)`` window (the probability that the target lies within it), because a real
        aircraft of 10–20 px spreads its posterior over its extent and a per-pixel maximum then
        favours point-like clutter; and Greedy 2 on the same blocks, ``P(i) − Σ`` of the 8 windows
        around it (eq. (9) at the window's scale: the paper's ζ is negative on any target spread over
        two or more pixels). 0 = eqs. (8) and (9) per pixel. Default 3 (7×7).
    confirm, confirm_radius
        Real profile: M-of-N confirmation and the radius (px) of a consistent peak
        (:mod:`skysentry.detect.confirm`). ``confirm`` is one ``(M, N)`` for every rule, or a mapping
        ``{rule: (M, N)}`` over :data:`CONFIRM_RULES` (rules it leaves out take
        :data:`DEFAULT_CONFIRM`'s); ``(1, 1)`` switches it off. Normalised to the full mapping. Default
        (None) :data:`DEFAULT_CONFIRM`: none for Greedy 1 and 2, 2 of 3 for the ISD and the
        single-frame baseline; 3 px. Until session 9 every rule took 2 of 3 (3 of 5 confirmed later
        and cost detections at zero false alarms on the dev set: docs/evaluation.md).
    scales
        Real profile: pyramid factors of the evidence (:func:`skysentry.detect.evidence.add_coarse_evidence`):
        besides the evidence of the frame itself (factor 1, always first), the frame averaged down
        by each further factor f gets its own morphology and normalisation (``norm_box`` / f) and its
        evidence, replicated over the f×f pixels it covers, raises the fine evidence where larger.
        The ``se`` then reaches targets about f times larger: an aircraft of 15–40 px, which the
        5×5 hat of the frame sees only at its corners. Default ``(1,)`` (off). Measured on the dev +
        real set and ``paper15`` (docs/evaluation.md, "Extended targets: evidence at coarser
        scales"): ``(1, 2, 4)`` detects 104 / 104 clips with Greedy 1 / 2 (101 / 102 without) and puts
        the peak on the large thermal aircraft it never reached, but costs the ISD (67 → 48) and the
        small synthetic targets of ``paper15`` (15 → 13 of 15, 220 m later); ``(1, 4)`` the same
        104 / 104 with the ISD at 62, but ``paper15`` seed 1 at 10 of 15 — so it is an option.
    noise_gate, noise_scales
        Real profile: the noise gate of the coarse scales (:mod:`skysentry.detect.noise`). The white
        noise of the frames is estimated (Immerkær's mask, trimmed mean, every 30 frames, a running
        average, in grey-level steps); while it is at least ``noise_gate`` steps (and until it falls
        below 0.8 of that) the evidence uses the factors ``noise_scales`` instead of ``scales``, because
        an aircraft's evidence is then limited by the noise, which the frame averaged down by 4 has a
        fourth of. Defaults 2.5 steps and ``(1, 4)``; ``noise_gate=None`` is off (docs/evaluation.md,
        §"The noise gate").
    defect_frames, defect_motion, defect_contrast
        Real profile: defective sensor pixels (:mod:`skysentry.detect.defects`). A pixel of the
        evidence that has been an isolated spike (more than ``defect_contrast`` noise levels above its
        8 neighbours) at the same place for ``defect_frames`` consecutive frames, while the camera
        moved at least ``defect_motion`` px, is a stuck or hot pixel. Its evidence is replaced by its
        neighbours' maximum. Defaults 10 frames, 2 px and 3 noise levels; ``defect_frames=None`` is off.
    pole_length, pole_level, pole_radius
        Real profile: ground-anchored vertical structure (:mod:`skysentry.detect.poles`). The vertical
        runs of evidence ≥ ``pole_level`` noise levels at least ``pole_length`` px long whose line
        reaches the ground (outside ``mask``, or the frame's bottom rows) — masts, poles, lamp posts
        — and ``pole_radius`` px around them have their evidence set to 0 after the clutter
        background (which still learns them). Defaults 15 px, 2 noise levels and 3 px;
        ``pole_length=None`` is off (docs/evaluation.md, §"Ground-anchored vertical structure").
    """

    profile: str = "real"
    polarity: str = "dark"
    se: str = "rect:5"
    patch: PatchSpec | None = None
    p_stay: float | None | str = "auto"
    p_enter: float = 0.01
    p_exit: float = 0.01
    scale: float = 1.0
    thresholds: Mapping[str, float] | None = None
    mask: np.ndarray | None = None
    search_mask: np.ndarray | None = None
    motion: str = "ground"
    bank: str = "scene"
    norm_box: int = 47
    norm_floor: float = 0.5
    clutter_alpha: float | None = 0.05
    clutter_radius: int = 1
    clutter_register: int = 1
    clutter_mode: str = "scene"
    kappa: float = 0.5
    evidence_cap: float = 16.0
    evidence_floor: float = 3.0
    pool: int = 3
    confirm: Any = None
    confirm_radius: float = 3.0
    scales: tuple[int, ...] = (1,)
    noise_gate: float | None = 2.5
    noise_scales: tuple[int, ...] = (1, 4)
    defect_frames: int | None = 10
    defect_motion: float = 2.0
    defect_contrast: float = 3.0
    pole_length: int | None = 15
    pole_level: float = 2.0
    pole_radius: int = 3

    def __post_init__(self) -> None:
        # numpy scalars (np.float32(0.01), np.int64(47)) are the numbers they hold: as Python scalars,
        # so that the checks below take them (they were refused with messages that showed a valid value)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.generic):
                object.__setattr__(self, f.name, v.item())
        if self.profile not in PROFILES:
            raise InvalidValueError(f"profile: unknown value '{self.profile}' (expected 'real' or 'paper')")
        paper = self.profile == "paper"
        if self.patch is None:
            object.__setattr__(self, "patch", "paper" if paper else "full")
        if isinstance(self.p_stay, str):
            if self.p_stay != "auto":
                raise InvalidValueError(f"p_stay: must be a probability, None or 'auto', got {self.p_stay!r}")
            object.__setattr__(self, "p_stay", 0.5 if paper else None)
        shipped = self.thresholds is None and not paper
        if self.thresholds is None:
            object.__setattr__(self, "thresholds", dict(DEFAULT_THRESHOLDS) if paper else {})
        self._check_real_video()
        if self.polarity not in POLARITIES:
            raise InvalidValueError(
                f"polarity: unknown value '{self.polarity}' (expected 'dark', 'bright' or 'both')"
            )
        if not isinstance(self.se, str) or not _SE_RE.match(self.se):
            raise InvalidValueError(f"se: expected 'rect:K', 'rect:RxC' or 'disk:R', got '{self.se}'")
        if self.se.startswith("rect:"):
            sizes = [int(x) for x in self.se[5:].split("x")]
            if any(s % 2 == 0 or s < 1 or s > 255 for s in sizes):
                raise InvalidValueError(
                    f"se: rectangle sides must be odd and between 1 and 255, got '{self.se}'"
                )
        elif int(self.se[5:]) > 127:
            raise InvalidValueError(f"se: disk radius must be at most 127, got '{self.se}'")
        resolve_patches(self.patch, self.p_stay)
        for name in ("p_enter", "p_exit"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not (0.0 <= float(v) <= 1.0):
                raise InvalidValueError(f"{name}: must be a probability in [0, 1], got {v}")
        if not isinstance(self.scale, int | float) or not math.isfinite(self.scale) or self.scale < 0:
            raise InvalidValueError(f"scale: must be finite and ≥ 0, got {self.scale}")
        check_scale(float(self.scale), 255.0, "uint8")
        if not isinstance(self.thresholds, Mapping):
            raise InvalidValueError("thresholds: expected a mapping rule → threshold")
        th: dict[str, float] = {}
        for k, v in self.thresholds.items():
            if k not in RULES:
                raise InvalidValueError(
                    f"thresholds: unknown rule '{k}' (expected {', '.join(repr(r) for r in RULES)})"
                )
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise InvalidValueError(f"thresholds[{k}]: must be a number, got {v!r}") from None
            if not math.isfinite(fv):
                raise InvalidValueError(f"thresholds[{k}]: must be finite, got {v}")
            lo, hi = THRESHOLD_RANGES[k]
            if not lo <= fv <= hi:
                raise InvalidValueError(
                    f"thresholds[{k}]: {fv:g} is outside [{lo:g}, {hi:g}], the range of the {k} statistic "
                    "(no frame could ever cross it, or every frame would)"
                )
            th[k] = fv
        if "baseline" in th and self.profile == "paper":
            raise InvalidValueError(
                "thresholds[baseline]: the single-frame rule on the normalised evidence is the real-video "
                "profile's (the paper profile has no such evidence)"
            )
        object.__setattr__(self, "thresholds", th)
        for name in ("mask", "search_mask"):
            if getattr(self, name) is None:
                continue
            m = _mask_array(getattr(self, name), name)
            if m.ndim != 2 or m.size == 0:
                raise ShapeError(f"{name}: expected a non-empty 2-D array, got shape {m.shape}")
            m = np.ascontiguousarray(m != 0)
            if not m.any():
                raise InvalidValueError(f"{name}: selects no pixel")
            m.flags.writeable = False
            object.__setattr__(self, name, m)
        if (
            self.mask is not None
            and self.search_mask is not None
            and self.mask.shape != self.search_mask.shape
        ):
            raise ShapeError(
                f"search_mask: shape {self.search_mask.shape} differs from the mask's {self.mask.shape}"
            )
        if shipped:
            object.__setattr__(self, "thresholds", real_thresholds(self))

    def _check_real_video(self) -> None:
        for name in ("scales", "noise_scales"):
            object.__setattr__(self, name, _check_scales(getattr(self, name), name))
        from .noise import check_noise_gate

        check_noise_gate(self.noise_gate)
        if self.noise_gate is not None:
            object.__setattr__(self, "noise_gate", float(self.noise_gate))
        if self.motion not in MOTIONS:
            raise InvalidValueError(
                f"motion: unknown value '{self.motion}' (expected 'ground', 'phase' or 'off')"
            )
        if self.bank not in BANKS:
            raise InvalidValueError(
                f"bank: unknown value '{self.bank}' (expected 'both', 'scene' or 'image')"
            )
        nb = self.norm_box
        if isinstance(nb, bool) or not isinstance(nb, int) or nb < 3 or nb % 2 == 0 or nb > 1001:
            raise InvalidValueError(f"norm_box: must be an odd integer in [3, 1001], got {nb!r}")
        if not _finite(self.norm_floor) or not 0 <= self.norm_floor <= 100:
            raise InvalidValueError(f"norm_floor: must be in [0, 100], got {self.norm_floor!r}")
        from .clutter import MIN_ALPHA

        ca = self.clutter_alpha
        if ca is not None and (not _finite(ca) or not MIN_ALPHA <= ca <= 1):
            raise InvalidValueError(f"clutter_alpha: must be in [{MIN_ALPHA:g}, 1] or None (off), got {ca!r}")
        cr = self.clutter_radius
        if isinstance(cr, bool) or not isinstance(cr, int) or not 0 <= cr <= 16:
            raise InvalidValueError(f"clutter_radius: must be an integer in [0, 16], got {cr!r}")
        cg = self.clutter_register
        if isinstance(cg, bool) or not isinstance(cg, int) or not 0 <= cg <= 8:
            raise InvalidValueError(f"clutter_register: must be an integer in [0, 8], got {cg!r}")
        pl = self.pool
        if isinstance(pl, bool) or not isinstance(pl, int) or not 0 <= pl <= 64:
            raise InvalidValueError(f"pool: must be an integer in [0, 64], got {pl!r}")
        if self.clutter_mode not in ("scene", "relative"):
            raise InvalidValueError(
                f"clutter_mode: unknown value '{self.clutter_mode}' (expected 'scene' or 'relative')"
            )
        if not _finite(self.kappa) or self.kappa <= 0:
            raise InvalidValueError(f"kappa: must be finite and > 0, got {self.kappa!r}")
        if not _finite(self.evidence_cap) or self.evidence_cap <= 0 or self.kappa * self.evidence_cap > 80:
            raise InvalidValueError(
                f"evidence_cap: must be > 0 with kappa·evidence_cap ≤ 80, got {self.evidence_cap!r}"
            )
        if not _finite(self.evidence_floor) or not 0 <= self.evidence_floor <= 1000:
            raise InvalidValueError(f"evidence_floor: must be in [0, 1000], got {self.evidence_floor!r}")
        object.__setattr__(self, "confirm", _normalise_confirm(self.confirm))
        if not _finite(self.confirm_radius) or self.confirm_radius < 0:
            raise InvalidValueError(f"confirm_radius: must be finite and ≥ 0, got {self.confirm_radius!r}")
        df, dm, dc = check_defects(self.defect_frames, self.defect_motion, self.defect_contrast)
        object.__setattr__(self, "defect_frames", df)
        object.__setattr__(self, "defect_motion", dm)
        object.__setattr__(self, "defect_contrast", dc)
        pl, pv, pr = check_poles(self.pole_length, self.pole_level, self.pole_radius)
        object.__setattr__(self, "pole_length", pl)
        object.__setattr__(self, "pole_level", pv)
        object.__setattr__(self, "pole_radius", pr)

    def patches(self) -> list[tuple[list[tuple[int, int]], list[float]]]:
        """The bank's ``(offsets, weights)`` pairs."""
        return resolve_patches(self.patch, self.p_stay)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict (the masks as lists of 0/1 rows)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["patch"] = _patch_to_json(self.patch)
        d["thresholds"] = dict(self.thresholds)
        d["confirm"] = {r: list(v) for r, v in self.confirm.items()}
        d["scales"] = list(self.scales)
        d["noise_scales"] = list(self.noise_scales)
        for name in ("mask", "search_mask"):
            m = getattr(self, name)
            d[name] = None if m is None else m.astype(np.uint8).tolist()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DetectorConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        if not isinstance(d, Mapping):
            raise InvalidValueError(f"config: expected a mapping of field → value, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(map(str, set(d) - names))  # str: a non-string key (1) is unknown too
        if unknown:
            raise InvalidValueError(f"config: unknown field(s) {', '.join(unknown)}")
        kw = dict(d)
        for name in ("mask", "search_mask"):
            if kw.get(name) is not None:
                kw[name] = _mask_array(kw[name], name, bool)
        return cls(**kw)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the config as JSON (atomically)."""
        _check_path(path)
        with atomic_open(path) as fh:
            fh.write(self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> DetectorConfig:
        """Read a config written by :meth:`save`."""
        p = Path(_check_path(path))
        try:
            data = read_json(p)
        except FileNotFoundError:
            raise InputError(f"{p}: no such file") from None
        except (OSError, ValueError) as exc:
            raise InputError(f"{p}: not a readable JSON config ({exc})") from None
        if not isinstance(data, dict):
            raise InputError(f"{p}: expected a JSON object")
        try:
            return cls.from_dict(data)
        except (InvalidValueError, ShapeError, DtypeError) as exc:
            # a bad value in the file: the same error type, its message led by the file's name
            raise type(exc)(f"{p}: {exc}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DetectorConfig):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))


def _check_scales(sc: Any, name: str) -> tuple[int, ...]:
    """``scales`` / ``noise_scales`` as a tuple of ints, or an InvalidValueError naming the field."""
    try:
        ok = (
            len(sc) >= 1
            and all(not isinstance(f, bool) and isinstance(f, int | np.integer) for f in sc)
            and int(sc[0]) == 1
            and all(int(a) < int(b) for a, b in zip(sc, sc[1:], strict=False))
            and int(sc[-1]) <= 16
        )
    except (TypeError, KeyError):  # a dict: KeyError 0
        ok = False
    if not ok:
        raise InvalidValueError(
            f"{name}: expected increasing integer factors from 1 up to 16, 1 first (e.g. (1, 2, 4)), got {sc!r}"
        )
    return tuple(int(f) for f in sc)
