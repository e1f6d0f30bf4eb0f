"""A small builder for self-contained HTML reports.

Everything the page shows is inside the one file: figures are PNG data URIs, an embedded video is a
data URI, the style sheet is inline; there is no JavaScript and nothing is fetched from the network
(the favicon is an empty data URI so browsers do not ask for one). A report opens from a USB stick,
an e-mail attachment or a CI artefact exactly as it was written.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_open
from ..errors import InputError, InvalidValueError

__all__ = ["Report", "markdown_to_html"]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_VIDEO_MIME = {".webm": "video/webm", ".mp4": "video/mp4", ".ogv": "video/ogg"}
#: Videos above this size are linked rather than embedded (bytes).
DEFAULT_EMBED_LIMIT = 25 * 1024 * 1024

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto; max-width: 1100px;
       padding: 1.5em; color: #1b1f24; line-height: 1.45; }
h1 { border-bottom: 2px solid #2b6cb0; padding-bottom: .3em; }
h2 { margin-top: 2em; border-bottom: 1px solid #ccd; padding-bottom: .2em; }
nav ol { columns: 2; }
figure { margin: 1.2em 0; text-align: center; }
figure img { max-width: 100%; height: auto; border: 1px solid #dde; }
figcaption { font-size: .92em; color: #444; margin-top: .4em; }
table { border-collapse: collapse; margin: 1em 0; font-size: .92em; }
th, td { border: 1px solid #ccd; padding: .25em .6em; text-align: right; }
th { background: #eef2f8; }
td.s, th.s { text-align: left; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .3em; }
.kv { display: flex; flex-wrap: wrap; gap: .8em; margin: 1em 0; }
.kv > div { border: 1px solid #ccd; border-radius: 6px; padding: .5em .9em; min-width: 10em; background: #f7f9fc; }
.kv .k { font-size: .82em; color: #555; }
.kv .v { font-size: 1.35em; font-weight: 600; }
.kv .u { font-size: .8em; color: #555; margin-left: .2em; }
pre { background: #f4f4f6; padding: .7em; overflow-x: auto; font-size: .85em; }
code { background: #f0f0f3; padding: 0 .2em; }
video { max-width: 100%; }
footer { margin-top: 3em; font-size: .8em; color: #777; }
"""


def _inline(text: str) -> str:
    """Escape, then apply the inline markup: ``code``, **bold**, *italic*."""
    parts = re.split(r"(`[^`]+`)", text)
    out = []
    for part in parts:
        if len(part) >= 2 and part.startswith("`") and part.endswith("`"):
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
            continue
        s = html.escape(part)
        s = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", s)
        s = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", s)
        out.append(s)
    return "".join(out)


_BULLET = re.compile(r"^\s*[-*] ")
_NUMBERED = re.compile(r"^\s*\d+[.)] ")


def markdown_to_html(text: str) -> str:
    """Render a small, safe subset of Markdown: paragraphs (blank-line separated), ``- `` bullet lists,
    ``1. `` numbered lists, ``#``-headings (rendered one level below the section), inline ``code``,
    **bold** and *italic*. Everything else is escaped — no raw HTML passes through.
    """
    blocks = re.split(r"\n\s*\n", text.strip("\n"))
    out: list[str] = []
    for block in blocks:
        lines = [ln.rstrip() for ln in block.splitlines() if ln.strip()]
        if not lines:
            continue
        if all(_BULLET.match(ln) for ln in lines):
            items = "".join("<li>" + _inline(_BULLET.sub("", ln)) + "</li>" for ln in lines)
            out.append(f"<ul>{items}</ul>")
        elif all(_NUMBERED.match(ln) for ln in lines):
            items = "".join("<li>" + _inline(_NUMBERED.sub("", ln)) + "</li>" for ln in lines)
            out.append(f"<ol>{items}</ol>")
        elif len(lines) == 1 and lines[0].startswith("#"):
            level = min(len(lines[0]) - len(lines[0].lstrip("#")) + 2, 6)
            out.append(f"<h{level}>{_inline(lines[0].lstrip('#').strip())}</h{level}>")
        else:
            out.append(f"<p>{_inline(' '.join(ln.strip() for ln in lines))}</p>")
    return "\n".join(out)


def _format_cell(value: Any, float_format: str) -> tuple[str, bool]:
    """(html text, is_text) for one table cell."""
    if value is None:
        return "", True
    if isinstance(value, bool):
        return ("yes" if value else "no"), True
    if isinstance(value, int):
        return str(value), False
    if isinstance(value, np.generic):
        value = value.item()
        if isinstance(value, bool):
            return ("yes" if value else "no"), True
        if isinstance(value, int):
            return str(value), False
    if isinstance(value, float):
        if math.isnan(value):
            return "–", False
        return html.escape(float_format.format(value)), False
    return html.escape(str(value)), True


class Report:
    """Build a self-contained HTML report, section by section.

    Parameters
    ----------
    title : str
        Page title and top heading.
    subtitle : str, optional
        A line of plain text under the title.

    Examples
    --------
    >>> r = Report("Demo")
    >>> r.section("Results").key_values({"range at detection": (2450.0, "m")}).text("**Done.**")  # doctest: +ELLIPSIS
    <skysentry.report.html.Report object ...>
    >>> "<strong>Done.</strong>" in r.html()
    True
    """

    def __init__(self, title: str, *, subtitle: str | None = None) -> None:
        if not isinstance(title, str) or not title.strip():
            raise InvalidValueError("title must be a non-empty string")
        self.title = title
        self.subtitle = subtitle
        self._parts: list[str | _VideoRef] = []
        self._sections: list[tuple[str, str]] = []
        self._n_figures = 0

    # ------------------------------------------------------------------ content
    def section(self, title: str) -> Report:
        """Start a new section (an ``<h2>`` with an anchor listed in the table of contents)."""
        if not isinstance(title, str) or not title.strip():
            raise InvalidValueError("section title must be a non-empty string")
        anchor = f"s{len(self._sections) + 1}"
        self._sections.append((anchor, title))
        self._parts.append(f'<h2 id="{anchor}">{html.escape(title)}</h2>')
        return self

    def text(self, text: str) -> Report:
        """Add text in the Markdown subset of :func:`markdown_to_html` (plain text works as is)."""
        if not isinstance(text, str):
            raise InvalidValueError(f"text must be a string, got {type(text).__name__}")
        self._parts.append(markdown_to_html(text))
        return self

    def code(self, text: str, *, caption: str | None = None) -> Report:
        """Add preformatted text (a configuration, a command line), optionally in a collapsible block."""
        pre = f"<pre>{html.escape(text)}</pre>"
        if caption:
            pre = f"<details><summary>{html.escape(caption)}</summary>{pre}</details>"
        self._parts.append(pre)
        return self

    def json(self, obj: Any, *, caption: str | None = None) -> Report:
        """Add a JSON-serialisable object (e.g. a run configuration) as indented, collapsible JSON."""
        return self.code(json.dumps(obj, indent=2, sort_keys=True, default=str), caption=caption)

    def key_values(
        self, items: Mapping[str, Any] | Iterable[tuple[str, Any]], *, float_format: str | None = None
    ) -> Report:
        """Add headline numbers as cards. A value may be ``(value, unit)``.

        Floats are shown with ``float_format`` if given, else whole numbers from 100 up (a range of
        2445 m) and three significant digits below (4.21 s).
        """
        pairs = list(items.items()) if isinstance(items, Mapping) else list(items)
        cells = []
        for pair in pairs:
            if not (isinstance(pair, tuple) and len(pair) == 2):
                raise InvalidValueError(f"key_values items must be (name, value) pairs, got {pair!r}")
            key, value = pair
            unit = ""
            if isinstance(value, tuple):
                if len(value) != 2:
                    raise InvalidValueError(f"key_values value for {key!r} must be value or (value, unit)")
                value, unit = value
            if float_format is not None:
                fmt = float_format
            elif (
                isinstance(value, float | np.floating)
                and math.isfinite(float(value))
                and abs(float(value)) >= 100
            ):
                fmt = "{:.0f}"
            else:
                fmt = "{:.3g}"
            text, _ = _format_cell(value, fmt)
            unit_html = f'<span class="u">{html.escape(str(unit))}</span>' if unit else ""
            cells.append(
                f'<div><div class="k">{html.escape(str(key))}</div><div class="v">{text or "–"}{unit_html}</div></div>'
            )
        self._parts.append(f'<div class="kv">{"".join(cells)}</div>')
        return self

    def table(
        self,
        data: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]] | Sequence[Sequence[Any]],
        *,
        header: Sequence[str] | None = None,
        caption: str | None = None,
        float_format: str = "{:.4g}",
    ) -> Report:
        """Add a table from a dict of columns, a list of row dicts, or a list of rows with ``header``."""
        columns, rows = _normalise_table(data, header)
        head = "".join(f'<th class="s">{html.escape(c)}</th>' for c in columns)
        body = []
        for row in rows:
            cells = []
            for v in row:
                text, is_text = _format_cell(v, float_format)
                cells.append(f'<td class="s">{text}</td>' if is_text else f"<td>{text}</td>")
            body.append(f"<tr>{''.join(cells)}</tr>")
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        self._parts.append(
            f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        )
        return self

    def figure(self, fig: Any, caption: str = "", *, dpi: int = 110) -> Report:
        """Embed a matplotlib Figure (rendered to PNG) or PNG bytes, with a caption."""
        if isinstance(fig, bytes | bytearray):
            png = bytes(fig)
            if not png.startswith(_PNG_MAGIC):
                raise InvalidValueError("figure bytes are not a PNG image")
        elif hasattr(fig, "savefig"):
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
            png = buf.getvalue()
        else:
            raise InvalidValueError(
                f"figure must be a matplotlib Figure or PNG bytes, got {type(fig).__name__}"
            )
        self._n_figures += 1
        uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        alt = html.escape(caption or f"Figure {self._n_figures}", quote=True)
        cap = f"<figcaption>Figure {self._n_figures}. {_inline(caption)}</figcaption>" if caption else ""
        self._parts.append(f'<figure><img src="{uri}" alt="{alt}">{cap}</figure>')
        return self

    def video(
        self,
        path: str | os.PathLike[str],
        caption: str = "",
        *,
        embed: bool | None = None,
        embed_limit: int = DEFAULT_EMBED_LIMIT,
    ) -> Report:
        """Add a video: embedded as a data URI when the browser can play it (``.webm``/``.mp4``/``.ogv``)
        and it is smaller than ``embed_limit`` (``embed=None``), else a link relative to the report.

        ``embed=True`` forces embedding (error for a format browsers do not play, e.g. FFV1 ``.mkv``);
        ``embed=False`` always links.
        """
        p = Path(path)
        if not p.is_file():
            raise InputError(f"video file not found: {p}")
        mime = _VIDEO_MIME.get(p.suffix.lower())
        size = p.stat().st_size
        if embed is None:
            embed = mime is not None and size <= embed_limit
        elif embed and mime is None:
            raise InvalidValueError(
                f"cannot embed {p.name}: browsers do not play {p.suffix or 'this'} files (use .webm or embed=False)"
            )
        if embed:
            uri = f"data:{mime};base64," + base64.b64encode(p.read_bytes()).decode("ascii")
            cap = f"<figcaption>{_inline(caption)}</figcaption>" if caption else ""
            self._parts.append(
                f'<figure><video controls muted preload="metadata" src="{uri}"></video>{cap}</figure>'
            )
        else:
            self._parts.append(_VideoRef(p.resolve(), caption))
        return self

    # ------------------------------------------------------------------ output
    def html(self, *, base_dir: str | os.PathLike[str] | None = None) -> str:
        """The complete HTML document. Linked videos are made relative to ``base_dir`` (default: cwd)."""
        base = Path(base_dir).resolve() if base_dir is not None else Path.cwd()
        body = []
        for part in self._parts:
            if isinstance(part, _VideoRef):
                rel = Path(os.path.relpath(part.path, base)).as_posix()
                label = _inline(part.caption) if part.caption else html.escape(part.path.name)
                body.append(
                    f'<p class="video">Video: <a href="{html.escape(rel, quote=True)}">{label}</a></p>'
                )
            else:
                body.append(part)
        toc = ""
        if len(self._sections) > 1:
            items = "".join(f'<li><a href="#{a}">{html.escape(t)}</a></li>' for a, t in self._sections)
            toc = f"<nav><ol>{items}</ol></nav>"
        sub = f"<p>{html.escape(self.subtitle)}</p>" if self.subtitle else ""
        from .. import __version__

        return (
            "<!DOCTYPE html>\n"
            '<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            '<link rel="icon" href="data:,">'
            f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style></head>\n<body>\n"
            f"<h1>{html.escape(self.title)}</h1>{sub}{toc}\n" + "\n".join(body) + "\n"
            f"<footer>Generated by skysentry {html.escape(__version__)}.</footer>\n</body></html>\n"
        )

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the report atomically (temporary file + rename) and return its path."""
        target = Path(path)
        text = self.html(base_dir=target.parent if str(target.parent) else ".")
        with atomic_open(target, "w", encoding="utf-8") as fh:
            fh.write(text)
        return target


class _VideoRef:
    """A linked (not embedded) video, resolved relative to the report when written."""

    __slots__ = ("caption", "path")

    def __init__(self, path: Path, caption: str) -> None:
        self.path = path
        self.caption = caption


def _normalise_table(data: Any, header: Sequence[str] | None) -> tuple[list[str], list[list[Any]]]:
    if isinstance(data, Mapping):
        columns = [str(k) for k in data]
        cols = [list(v) for v in data.values()]
        lengths = {len(c) for c in cols}
        if len(lengths) > 1:
            raise InvalidValueError(f"table columns have different lengths: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
        return columns, [[c[i] for c in cols] for i in range(n)]
    if isinstance(data, str | bytes) or not isinstance(data, Sequence):
        raise InvalidValueError("table data must be a dict of columns or a list of rows")
    rows = list(data)
    if rows and all(isinstance(r, Mapping) for r in rows):
        keys: list[Any] = []
        for r in rows:
            for k in r:
                if k not in keys:
                    keys.append(k)
        return [str(k) for k in keys], [[r.get(k) for k in keys] for r in rows]
    if header is None:
        raise InvalidValueError("a table given as a list of rows needs header=")
    columns = [str(h) for h in header]
    out = []
    for i, r in enumerate(rows):
        if isinstance(r, str | bytes) or not isinstance(r, Sequence) or len(r) != len(columns):
            raise InvalidValueError(f"table row {i} must be a sequence of {len(columns)} values")
        out.append(list(r))
    return columns, out
