"""skysentry.imageparams — the intruder's image parameters (x, y, S_x, S_y) measured from frames.

Segmentation of the detector's morphology output around a declared pixel (:func:`segment`,
:func:`extract_image_params`), camera-centred coordinates and ego-motion compensation from known
attitude (:func:`compensate_ego_motion`), and the per-frame stream of measurements after a declaration
(:class:`ImageParamsTracker`), as seed 001 (Bauer et al.), eq. (1) and Section IV, assume.
"""

from __future__ import annotations

from .egomotion import (
    CAMERA_TO_BODY,
    Camera,
    camera_to_reference_rotation,
    compensate_ego_motion,
    compensate_points,
    euler_to_rotation,
    to_camera_centred,
)
from .extract import ExtractionConfig, ImageParams, Segmentation, extract_image_params, segment
from .track import ImageParamsTracker, Measurement

__all__ = [
    "CAMERA_TO_BODY",
    "Camera",
    "ExtractionConfig",
    "ImageParams",
    "ImageParamsTracker",
    "Measurement",
    "Segmentation",
    "camera_to_reference_rotation",
    "compensate_ego_motion",
    "compensate_points",
    "euler_to_rotation",
    "extract_image_params",
    "segment",
    "to_camera_centred",
]
