"""Render the evaluation report (Markdown and a self-contained HTML page) from report sections.

The report never computes a number itself: every figure comes from the metrics dict that the
experiments returned (``metrics.json``), so the report, the PNGs and ``metrics.json`` cannot
disagree. The HTML page embeds every figure as a base64 ``data:`` URI, so it can be mailed or
archived as one file; the Markdown report links the PNGs beside it.

Table cells that start with spaces are sub-rows of the row above: the renderers keep that indent
(a padded cell in HTML, em spaces in Markdown) instead of letting it collapse.
"""

from __future__ import annotations

import base64
import html
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

from shared_control.state import atomic_write_bytes

__all__ = ["Figure", "Section", "render_html", "render_markdown", "write_report"]


@dataclass
class Figure:
    """One figure of a section: a PNG file (relative to the report folder) and its caption."""

    path: str
    caption: str = ""


@dataclass
class Section:
    """One part of the report.

    Attributes
    ----------
    title : str
        Heading.
    paragraphs : list of str
        Prose (inline ``code`` and ``**bold**`` are rendered).
    header : list of str, optional
        Column names of the table.
    rows : list of list of str
        Table rows; a first cell starting with spaces is an indented sub-row.
    images : list of Figure or str
        Figures (a bare string is a PNG path without caption).
    warnings : list of str
        Shown in a highlighted block before everything else of the section: what the data
        cannot support (one ADL, a constant accelerometer, too few trials, ...).
    """

    title: str
    paragraphs: list[str] = field(default_factory=list)
    header: list[str] | None = None
    rows: list[list[str]] = field(default_factory=list)
    images: list[Figure | str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _figures(s: Section) -> list[Figure]:
    return [f if isinstance(f, Figure) else Figure(str(f)) for f in s.images]


def _indent(cell: str) -> tuple[int, str]:
    """(indent level, text) of a table cell: two leading spaces are one level."""
    text = cell.lstrip(" ")
    return (len(cell) - len(text) + 1) // 2, text


# ------------------------------------------------------------------------------- Markdown
def _md_cell(cell: str) -> str:
    level, text = _indent(str(cell))
    return "&emsp;" * (2 * level) + text.replace("|", "\\|")


def render_markdown(title: str, sections: list[Section]) -> str:
    """The report as GitHub-flavoured Markdown (figures linked by file name)."""
    out = [f"# {title}", ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        for w in s.warnings:
            out += [f"> **Warning.** {w}", ""]
        for p in s.paragraphs:
            out += [p, ""]
        if s.header:
            out.append("| " + " | ".join(s.header) + " |")
            out.append("|" + "---|" * len(s.header))
            for r in s.rows:
                out.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
            out.append("")
        for f in _figures(s):
            out += [f"![{Path(f.path).stem}]({f.path})", ""]
            if f.caption:
                out += [f"*{f.caption}*", ""]
    return "\n".join(out)


# ----------------------------------------------------------------------------------- HTML
def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    t = re.sub(r"(?<![\w*])\*([^*\s][^*]*?)\*(?![\w*])", r"<em>\1</em>", t)
    return t


def _nav_labels(sections: list[Section]) -> list[str]:
    """Short names for the contents line: the part before the colon, unless two share it."""
    short = [s.title.split(":")[0] for s in sections]
    return [a if short.count(a) == 1 else s.title for a, s in zip(short, sections, strict=True)]


def _slug(title: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-") or "section"


def _png_size(data: bytes) -> tuple[int, int] | None:
    """Width and height in pixels from a PNG header (None when it is not a PNG)."""
    if len(data) < 24 or data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", data[16:24])


def _td(cell: str, tag: str = "td") -> str:
    level, text = _indent(str(cell))
    attr = f" class='sub{min(level, 3)}'" if level else ""
    return f"<{tag}{attr}>{_inline(text)}</{tag}>"


_CSS = """
body{font-family:system-ui,sans-serif;max-width:62rem;margin:2rem auto;padding:0 1rem;
line-height:1.45;color:#1b1b1b}
h2{margin-top:2.4rem;border-bottom:1px solid #ddd;padding-bottom:.2rem}
table{border-collapse:collapse;margin:1rem 0;font-size:.92rem}
td,th{border:1px solid #bbb;padding:.3rem .6rem;text-align:left;vertical-align:top}
th{background:#eee}
td.sub1{padding-left:1.8rem}td.sub2{padding-left:3rem}td.sub3{padding-left:4.2rem}
code{background:#f3f3f3;padding:0 .2rem}
.warning{background:#fff4d6;border-left:.35rem solid #e0a000;padding:.5rem .9rem;margin:1rem 0}
figure{margin:1.2rem 0}
figure.wide{width:min(calc(100vw - 2rem),var(--w));position:relative;left:50%;
transform:translateX(-50%)}
figure img{width:100%;height:auto;display:block;border:1px solid #eee}
figcaption{max-width:62rem;margin:.4rem auto 0;font-size:.9rem;color:#444}
nav{font-size:.92rem;margin-bottom:1rem}a{color:#0b5cad}
"""


def _figure_html(out_dir: Path | None, f: Figure) -> str:
    src = html.escape(f.path)
    size = None
    if out_dir is not None:
        try:
            data = (out_dir / f.path).read_bytes()
        except OSError:
            data = b""
        if data:
            size = _png_size(data)
            src = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    alt = html.escape(Path(f.path).stem)
    if size:
        w, h = size
        head = (f"<figure class='wide' style='--w:{w}px'><img src='{src}' alt='{alt}' "
                f"width='{w}' height='{h}'>")
    else:
        head = f"<figure><img src='{src}' alt='{alt}'>"
    cap = f"<figcaption>{_inline(f.caption)}</figcaption>" if f.caption else ""
    return head + cap + "</figure>"


def render_html(title: str, sections: list[Section], out_dir: Path | None = None) -> str:
    """The same report as one HTML page.

    Parameters
    ----------
    title : str
        Page title.
    sections : list of Section
        The content.
    out_dir : Path, optional
        The folder holding the figures: each PNG is read from there and embedded as a
        ``data:`` URI (the page is then self-contained). Without it figures are linked.
    """
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
           "<meta name='viewport' content='width=device-width, initial-scale=1'>",
           f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
           f"<h1>{html.escape(title)}</h1>",
           "<nav><strong>Contents:</strong> " + " · ".join(
               f"<a href='#{_slug(s.title)}'>{html.escape(label)}</a>"
               for s, label in zip(sections, _nav_labels(sections), strict=True)) + "</nav>"]
    for s in sections:
        out.append(f"<h2 id='{_slug(s.title)}'>{html.escape(s.title)}</h2>")
        out += [f"<div class='warning' role='note'><strong>Warning.</strong> {_inline(w)}</div>"
                for w in s.warnings]
        out += [f"<p>{_inline(p)}</p>" for p in s.paragraphs]
        if s.header:
            out.append("<table><thead><tr>" + "".join(_td(h, "th") for h in s.header)
                       + "</tr></thead><tbody>")
            out += ["<tr>" + "".join(_td(c) for c in r) + "</tr>" for r in s.rows]
            out.append("</tbody></table>")
        out += [_figure_html(out_dir, f) for f in _figures(s)]
    out.append("</body></html>")
    return "\n".join(out)


def _write_text(path: Path, text: str) -> None:
    """Write ``text`` atomically (a fresh temporary renamed over ``path``, never through a
    symbolic link)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_report(out_dir: Path, title: str, sections: list[Section]) -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` into ``out_dir``.

    Returns
    -------
    tuple of Path
        ``(report.md, report.html)``.
    """
    out_dir = Path(out_dir)
    md = out_dir / "report.md"
    page = out_dir / "report.html"
    _write_text(md, render_markdown(title, sections))
    _write_text(page, render_html(title, sections, out_dir))
    return md, page
