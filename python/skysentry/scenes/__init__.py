"""skysentry.scenes — synthetic sky encounters with ground truth.

A renderer of dim aircraft against textured cloud fields (camera, sky gradient, procedural clouds with
small dark blob features, optional ground, an intruder drawn from a 3-D vertex set at its true range,
Koschmieder attenuation, optics blur, sub-pixel placement, jitter, shot and read noise), and the
``paper15`` encounter set modelled on seed 000's flight data. See ``docs/renderer.md``.
"""

from __future__ import annotations

from .aircraft import AircraftModel, cessna172, get_aircraft, scaneagle
from .config import CameraConfig, CloudConfig, EncounterConfig, GroundConfig, SceneConfig, SequenceConfig
from .encounter import Encounter, iter_sequence, render_sequence, scene_from_json
from .paper15 import Paper15Config, paper15_sequences, render_paper15
from .render import FrameTruth, Renderer, head_on_attitude, koschmieder_transmission, project_points

__all__ = [
    "AircraftModel",
    "CameraConfig",
    "CloudConfig",
    "Encounter",
    "EncounterConfig",
    "FrameTruth",
    "GroundConfig",
    "Paper15Config",
    "Renderer",
    "SceneConfig",
    "SequenceConfig",
    "cessna172",
    "get_aircraft",
    "head_on_attitude",
    "iter_sequence",
    "koschmieder_transmission",
    "paper15_sequences",
    "project_points",
    "render_paper15",
    "render_sequence",
    "scaneagle",
    "scene_from_json",
]
