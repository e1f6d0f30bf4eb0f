"""skysentry.onboard — the unit on the aircraft: a live camera in, MAVLink alerts out (``skysentry watch``).

Frame sources and pacing (:mod:`.source`, :mod:`.stream`), the camera file (:mod:`.camera`), the chain
detector → image parameters → decision and the loop (:mod:`.watch`), the MAVLink adapter (:mod:`.mavlink`),
the miss distances of ``COLLISION`` (:mod:`.miss`), the output threads (:mod:`.outputs`), JSON Lines events (:mod:`.events`), AOT results (:mod:`.aot`) and a simulated vehicle to test against
(:mod:`.vehicle`, ``skysentry sim-vehicle``). See docs/onboard.md.
"""

from __future__ import annotations

from .aot import AotWriter, check_aot, detection_entry
from .camera import CameraMount, load_camera
from .events import EventWriter
from .miss import DEFAULT_INTRUDER_SIZE_M, MissDistance, miss_distance
from .outputs import OutputWorker
from .source import Frame, FrameSource, LatestFrame, OpenCVSource, SimSource, StreamSource, open_source
from .watch import Chain, ChainStep, Watch, WatchOptions, decision_config_for

__all__ = [
    "DEFAULT_INTRUDER_SIZE_M",
    "AotWriter",
    "CameraMount",
    "Chain",
    "ChainStep",
    "EventWriter",
    "Frame",
    "FrameSource",
    "LatestFrame",
    "MissDistance",
    "OpenCVSource",
    "OutputWorker",
    "SimSource",
    "StreamSource",
    "Watch",
    "WatchOptions",
    "check_aot",
    "decision_config_for",
    "detection_entry",
    "load_camera",
    "miss_distance",
    "open_source",
]
