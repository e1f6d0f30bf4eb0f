"""Straight-line encounter geometry and sequence rendering into the dataset layout."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .._io import progress, read_json
from ..errors import InputError, InvalidValueError
from ..video import write_frames, write_video
from .config import EncounterConfig, SequenceConfig
from .render import FrameTruth, Renderer

__all__ = ["Encounter", "render_sequence", "iter_sequence", "TRUTH_COLUMNS"]

TRUTH_COLUMNS = ("frame", "present", "x", "y", "w", "h", "range_m")


class Encounter:
    """Relative kinematics of one encounter (constant velocities), expressed in the camera frame.

    World frame north-east-down; the camera aircraft flies north at ``own_speed_mps`` and is at the
    origin at the closest point of approach; the intruder heads ``180° + heading_offset_deg``. The miss
    vector at CPA is (east, up) = (``miss_lateral_m``, ``miss_vertical_m``) made orthogonal to the
    relative velocity. Time 0 is frame 0; the intruder is at ``onset_range_m`` at ``onset_frame``.
    """

    def __init__(self, enc: EncounterConfig, fps: float) -> None:
        self.config = enc
        self.fps = float(fps)
        psi = math.pi + math.radians(enc.heading_offset_deg)
        self.v_own = np.array([enc.own_speed_mps, 0.0, 0.0])
        self.v_int = enc.intruder_speed_mps * np.array([math.cos(psi), math.sin(psi), 0.0])
        self.v_rel = self.v_int - self.v_own
        speed = float(np.linalg.norm(self.v_rel))
        if speed <= 0:
            raise InvalidValueError("encounter: relative velocity is zero (no closing)")
        d = np.array([0.0, enc.miss_lateral_m, -enc.miss_vertical_m])
        u = self.v_rel / speed
        d = d - u * float(d @ u)
        miss = float(np.linalg.norm(d))
        if miss >= enc.onset_range_m:
            raise InvalidValueError("encounter: the miss distance exceeds onset_range_m")
        self.miss = d
        self.closing_speed = speed
        t_on = enc.onset_frame / self.fps
        self.t_cpa = t_on + math.sqrt(enc.onset_range_m**2 - miss**2) / speed
        p = math.radians(enc.camera_pitch_deg)
        # rows of the world→camera rotation: X right (east), Y down, Z boresight
        self.r_wc = np.array(
            [[0.0, 1.0, 0.0], [math.sin(p), 0.0, math.cos(p)], [math.cos(p), 0.0, -math.sin(p)]]
        )
        c, s = math.cos(psi), math.sin(psi)
        r_bw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # body → world (yaw ψ, level)
        self.attitude = self.r_wc @ r_bw

    def relative_world(self, k: int) -> np.ndarray:
        """Intruder position relative to the camera aircraft at frame ``k`` (NED, metres)."""
        return self.miss + self.v_rel * (k / self.fps - self.t_cpa)

    def position_camera(self, k: int) -> np.ndarray | None:
        """Intruder position in the camera frame at frame ``k`` (None before onset)."""
        if k < self.config.onset_frame:
            return None
        return self.r_wc @ self.relative_world(k)


def iter_sequence(config: SequenceConfig) -> Iterator[tuple[np.ndarray, FrameTruth]]:
    """Yield ``(image, truth)`` for every frame of a sequence."""
    renderer = Renderer(config.scene)
    enc = Encounter(config.encounter, config.scene.camera.fps) if config.encounter is not None else None
    for k in range(config.n_frames):
        pos = enc.position_camera(k) if enc is not None else None
        att = enc.attitude if enc is not None else None
        yield renderer.frame(k, pos, intruder_attitude=att)


def _fmt(v: float, digits: int = 3) -> str:
    return "" if not math.isfinite(v) else f"{v:.{digits}f}"


def _meta(config: SequenceConfig) -> dict[str, object]:
    cam = config.scene.camera
    return {
        "fps": cam.fps,
        "polarity": config.polarity,
        "sensor": f"synthetic {cam.bit_depth}-bit grey camera, {cam.width}x{cam.height}, f={cam.f_px:.1f} px",
        "source": "skysentry render (synthetic; see render.json)",
        "licence": "CC0-1.0",
    }


def render_sequence(
    config: SequenceConfig,
    out_dir: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    show_progress: bool | None = None,
) -> Path:
    """Render one sequence into ``out_dir`` in the dataset layout.

    Writes ``frames/NNNNNN.png`` (or ``video.mkv``, FFV1), ``truth.csv`` (``frame,present,x,y,w,h,range_m``),
    ``meta.json`` and ``render.json`` (the full :class:`SequenceConfig`, to repeat the render). The
    sequence is written into a temporary folder beside ``out_dir`` and renamed at the end, so a failure
    leaves nothing behind.

    Returns
    -------
    pathlib.Path
        ``out_dir``.
    """
    if not isinstance(config, SequenceConfig):
        raise InvalidValueError(f"config must be a SequenceConfig, got {type(config).__name__}")
    out = Path(out_dir)
    if out.exists() and not overwrite:
        raise InputError(f"{out}: already exists (pass overwrite=True / --overwrite)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        truths: list[FrameTruth] = []
        frames_iter = progress(
            iter_sequence(config), total=config.n_frames, desc=out.name, unit="frame", enable=show_progress
        )

        def images() -> Iterator[np.ndarray]:
            for img, truth in frames_iter:
                truths.append(truth)
                yield img

        if config.fmt == "png":
            write_frames(tmp / "frames", images())
        else:
            if config.scene.camera.bit_depth != 8:
                raise InvalidValueError(
                    "fmt='mkv' (FFV1) is written 8-bit only; use fmt='png' for 16-bit frames"
                )
            write_video(tmp / "video.mkv", images(), config.scene.camera.fps)
        with open(tmp / "truth.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(TRUTH_COLUMNS)
            for t in truths:
                if t.present:
                    wr.writerow([t.frame, 1, _fmt(t.x), _fmt(t.y), _fmt(t.w), _fmt(t.h), _fmt(t.range_m, 1)])
                else:
                    wr.writerow([t.frame, 0, "", "", "", "", ""])
        (tmp / "meta.json").write_text(json.dumps(_meta(config), indent=2) + "\n")
        (tmp / "render.json").write_text(json.dumps(config.to_dict(), indent=2) + "\n")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def scene_from_json(path: str | os.PathLike[str]) -> SequenceConfig:
    """Read a :class:`SequenceConfig` from a JSON file (as written to ``render.json``)."""
    p = Path(path)
    try:
        data = read_json(p)
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text JSON file (undecodable bytes)") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read render config: {exc}") from exc
    try:
        return SequenceConfig.from_dict(data)
    except (InvalidValueError, TypeError, KeyError, AttributeError) as exc:
        raise InvalidValueError(f"{p}: {exc}") from None
