"""skysentry.report — self-contained HTML reports, the closed-loop figures and the overlay video.

* :class:`Report`: sections, Markdown-ish text, tables, headline numbers, figures (PNG data URIs) and
  videos, written atomically as one HTML file with no external resources and no JavaScript.
* Figures (plain numpy in, matplotlib ``Figure`` out): :func:`plot_encounter_views`,
  :func:`plot_frame_with_detection`, :func:`plot_detection_statistics`, :func:`plot_image_parameters`;
  for campaigns :func:`plot_detection_ranges` and :func:`plot_decision_vs_cpa`.
* :func:`write_encounter_report`: the whole one-encounter closed-loop report from an
  :class:`EncounterRecord` of plain arrays.
* Video: :class:`OverlayVideoWriter` and :func:`draw_overlay` (box, crosshair, text on camera frames).
"""

from __future__ import annotations

from .encounter import EncounterRecord, FrameSnapshot, record_fields_from_timeline, write_encounter_report
from .figures import (
    NMAC_HORIZONTAL_M,
    NMAC_VERTICAL_M,
    plot_decision_vs_cpa,
    plot_detection_ranges,
    plot_detection_statistics,
    plot_encounter_views,
    plot_frame_with_detection,
    plot_image_parameters,
)
from .html import Report, markdown_to_html
from .video import CODECS, OverlayVideoWriter, draw_overlay, to_display

__all__ = [
    "CODECS",
    "EncounterRecord",
    "FrameSnapshot",
    "NMAC_HORIZONTAL_M",
    "NMAC_VERTICAL_M",
    "OverlayVideoWriter",
    "Report",
    "draw_overlay",
    "markdown_to_html",
    "plot_decision_vs_cpa",
    "plot_detection_ranges",
    "plot_detection_statistics",
    "plot_encounter_views",
    "plot_frame_with_detection",
    "plot_image_parameters",
    "record_fields_from_timeline",
    "to_display",
    "write_encounter_report",
]
