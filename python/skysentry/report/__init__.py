"""skysentry.report — self-contained HTML reports, the closed-loop figures and the overlay video.

* :class:`Report`: sections, Markdown-ish text, tables, headline numbers, figures (PNG data URIs) and
  videos, written atomically as one HTML file with no external resources and no JavaScript.
* Figures (plain numpy in, matplotlib ``Figure`` out): :func:`plot_encounter_views`,
  :func:`plot_frame_with_detection`, :func:`plot_detection_statistics`, :func:`plot_image_parameters`.
* Video: :class:`OverlayVideoWriter` and :func:`draw_overlay` (box, crosshair, text on camera frames).
"""

from __future__ import annotations

from .figures import (
    NMAC_HORIZONTAL_M,
    NMAC_VERTICAL_M,
    plot_detection_statistics,
    plot_encounter_views,
    plot_frame_with_detection,
    plot_image_parameters,
)
from .html import Report, markdown_to_html
from .video import CODECS, OverlayVideoWriter, draw_overlay, to_display

__all__ = [
    "CODECS",
    "NMAC_HORIZONTAL_M",
    "NMAC_VERTICAL_M",
    "OverlayVideoWriter",
    "Report",
    "draw_overlay",
    "markdown_to_html",
    "plot_detection_statistics",
    "plot_encounter_views",
    "plot_frame_with_detection",
    "plot_image_parameters",
    "to_display",
]
