"""``paper15``: 15 head-on / near-collision encounters like seed 000's flight data, plus clutter-only sequences.

Seed 000 (Section III) evaluates on 15 near mid-air collision course encounters of a Cessna 172 with a
ScanEagle camera aircraft; in Case 10 the aircraft is visually present only in frames 680–800 of the
sequence, and the declarations at frames 698/705 correspond to ranges 2542.4 m / 2479.8 m, i.e. about
8.9 m of closing per frame — the cruise speeds (≈ 60 m/s and ≈ 25 m/s, closing ≈ 85 m/s) at ≈ 10 frames/s.

The synthetic set keeps those proportions, scaled down so a whole render + evaluation takes minutes:
each sequence has a clutter-only lead-in (60 % of the frames by default) and the intruder is present
only in the last 40 %, entering at 2.8–3.2 km; cloud fields, visibility, miss distances and heading
offsets vary from case to case. ``n_clutter`` extra sequences contain clouds only.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import atomic_dir, atomic_open, progress
from ..errors import InputError, InvalidValueError
from .config import CameraConfig, CloudConfig, EncounterConfig, SceneConfig, SequenceConfig
from .encounter import render_sequence

__all__ = ["Paper15Config", "paper15_sequences", "render_paper15"]


@dataclass(frozen=True, kw_only=True)
class Paper15Config:
    """Parameters of the ``paper15`` set.

    Parameters
    ----------
    seed : int
        Seed of every random choice (each sequence gets its own derived seed).
    width, height : int
        Image size. The focal length is fixed (``focal_px``) so the aircraft has the same size in pixels
        whatever the image size; a smaller image has a narrower field of view.
    focal_px : float
        Focal length in pixels (600 px: 1.67 mrad per pixel, a 56° field of view at 640 px).
    n_frames : int
        Frames per sequence.
    onset_fraction : float
        Fraction of each sequence before the intruder appears (Case 10: 680/800 = 0.85; default 0.6).
    n_encounters, n_clutter : int
        Number of encounter and clutter-only sequences.
    fps : float
        Frame rate (10 frames/s, from Case 10's numbers).
    fmt : str
        'png' or 'mkv'.
    """

    seed: int = 0
    width: int = 480
    height: int = 360
    focal_px: float = 900.0
    n_frames: int = 300
    onset_fraction: float = 0.6
    n_encounters: int = 15
    n_clutter: int = 3
    fps: float = 10.0
    fmt: str = "png"

    def __post_init__(self) -> None:
        if not 0 <= self.onset_fraction < 1:
            raise InvalidValueError(f"onset_fraction must be in [0, 1), got {self.onset_fraction!r}")
        if self.n_frames < 2:
            raise InvalidValueError(f"n_frames must be >= 2, got {self.n_frames!r}")
        if self.n_encounters < 0 or self.n_clutter < 0 or self.n_encounters + self.n_clutter == 0:
            raise InvalidValueError("n_encounters and n_clutter must be >= 0 and not both 0")


def _scene(rng: np.random.Generator, cfg: Paper15Config, seed: int, heavy: bool) -> SceneConfig:
    cam = CameraConfig(
        width=cfg.width,
        height=cfg.height,
        focal_px=cfg.focal_px,
        fps=cfg.fps,
        exposure_electrons=float(rng.uniform(80000, 150000)),
        read_noise_electrons=20.0,
        psf_sigma_px=float(rng.uniform(0.5, 0.6)),
        jitter_px=float(
            rng.uniform(0.05, 0.2)
        ),  # residual after stabilisation (seed 000 used GPS-INS stabilised data)
        jitter_corr=0.9,
    )
    sky_zenith = float(rng.uniform(0.5, 0.6))
    sky_horizon = float(rng.uniform(0.66, 0.76))
    # Clouds a little brighter than the sky with soft edges (the hazy, textured cloud fields of Fig. 1),
    # so that their morphology response is of the order of the aircraft's, not far above it.
    clouds = CloudConfig(
        coverage=float(rng.uniform(0.45, 0.75) if heavy else rng.uniform(0.15, 0.55)),
        scale_px=float(rng.uniform(90, 260)),
        edge_texture=float(rng.uniform(0.2, 0.5)),
        softness=float(rng.uniform(0.5, 0.9)),
        min_feature_px=6.0,
        brightness=sky_horizon + float(rng.uniform(0.04, 0.12)),
        shading=float(rng.uniform(0.01, 0.03)),
        blob_density=float(rng.uniform(2.0, 6.0)),
        blob_sigma_px=(1.0, 2.5),
        blob_contrast=(0.002, 0.02),
        drift_px_per_frame=(float(rng.uniform(-0.06, 0.06)), float(rng.uniform(-0.02, 0.02))),
    )
    return SceneConfig(
        camera=cam,
        clouds=clouds,
        ground=None,
        sky_zenith=sky_zenith,
        sky_horizon=sky_horizon,
        visibility_m=float(rng.uniform(8000, 15000)),
        intruder="cessna172",
        intruder_radiance=float(rng.uniform(0.12, 0.25)),
        max_shift_px=max(8.0, 0.07 * cfg.n_frames + 4.0),
        seed=seed,
    )


def paper15_sequences(config: Paper15Config | None = None) -> dict[str, SequenceConfig]:
    """Return the ``{sequence name: SequenceConfig}`` of the set (``case01`` … ``case15``, ``clutter01`` …)."""
    cfg = config or Paper15Config()
    rng = np.random.default_rng([cfg.seed, 15])
    onset = int(round(cfg.onset_fraction * cfg.n_frames))
    out: dict[str, SequenceConfig] = {}
    for i in range(cfg.n_encounters):
        seed = int(rng.integers(0, 2**31 - 1))
        scene = _scene(rng, cfg, seed, heavy=False)
        enc = EncounterConfig(
            own_speed_mps=25.0,
            intruder_speed_mps=60.0,
            heading_offset_deg=float(rng.uniform(-8, 8)),
            # The intruder passes a little above and to the side, so it drifts slowly up and sideways in
            # the image: the motion the Fig. 3 transition patch (side and above pixels) models.
            miss_lateral_m=float(rng.uniform(-40, 40)),
            miss_vertical_m=float(rng.uniform(20, 80)),
            onset_frame=onset,
            onset_range_m=float(rng.uniform(2800, 3200)),
            camera_pitch_deg=float(rng.uniform(-1.0, 1.0)),
        )
        out[f"case{i + 1:02d}"] = SequenceConfig(
            scene=scene, encounter=enc, n_frames=cfg.n_frames, fmt=cfg.fmt, polarity="dark"
        )
    for j in range(cfg.n_clutter):
        seed = int(rng.integers(0, 2**31 - 1))
        scene = _scene(rng, cfg, seed, heavy=True)
        out[f"clutter{j + 1:02d}"] = SequenceConfig(
            scene=scene, encounter=None, n_frames=cfg.n_frames, fmt=cfg.fmt, polarity="dark"
        )
    return out


def render_paper15(
    out_dir: str | os.PathLike[str],
    config: Paper15Config | None = None,
    *,
    overwrite: bool = False,
    show_progress: bool | None = None,
) -> list[Path]:
    """Render the whole set into ``out_dir`` (one sequence folder each) and save ``paper15.json``."""
    cfg = config or Paper15Config()
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise InputError(f"{out}: exists and is not empty (use overwrite=True / --overwrite)")
    seqs = paper15_sequences(cfg)
    # the whole set is written under a temporary name beside ``out`` and renamed at the end: a failure
    # or Ctrl-C halfway leaves no partial data set (docs/errors.md)
    with atomic_dir(out) as tmp:
        for name, seq in progress(
            seqs.items(), total=len(seqs), desc="paper15", unit="seq", enable=show_progress
        ):
            render_sequence(seq, tmp / name, overwrite=True, show_progress=False)
        with atomic_open(tmp / "paper15.json") as fh:
            json.dump(dataclasses.asdict(cfg), fh, indent=2)
            fh.write("\n")
    return [out / name for name in seqs]
