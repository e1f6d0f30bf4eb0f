"""Frame source for the evaluator: the project's video module (:mod:`skysentry.video`)."""

from __future__ import annotations

from ..video import frame_count, image_files, read_frames

__all__ = ["frame_count", "image_files", "read_frames"]
