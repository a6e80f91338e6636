"""Render the evaluation report (Markdown and HTML) from ``metrics.json`` data.

The report never computes a number itself: every figure comes from the metrics dict that the
experiments returned, so the report, the PNGs and ``metrics.json`` cannot disagree.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Section", "render_html", "render_markdown", "write_report"]


@dataclass
class Section:
    """One part of the report: a heading, paragraphs, an optional table and figures."""

    title: str
    paragraphs: list[str] = field(default_factory=list)
    header: list[str] | None = None
    rows: list[list[str]] = field(default_factory=list)
    images: list[str] = field(default_factory=list)


def render_markdown(title: str, sections: list[Section]) -> str:
    """The report as GitHub-flavoured Markdown."""
    out = [f"# {title}", ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        for p in s.paragraphs:
            out += [p, ""]
        if s.header:
            out.append("| " + " | ".join(s.header) + " |")
            out.append("|" + "---|" * len(s.header))
            for r in s.rows:
                out.append("| " + " | ".join(str(c) for c in r) + " |")
            out.append("")
        for img in s.images:
            out += [f"![{Path(img).stem}]({img})", ""]
    return "\n".join(out)


def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return t


def render_html(title: str, sections: list[Section]) -> str:
    """The same report as a standalone HTML page."""
    css = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;"
           "line-height:1.45}table{border-collapse:collapse;margin:1rem 0}td,th{border:1px solid "
           "#bbb;padding:.3rem .6rem;text-align:left}th{background:#eee}img{max-width:100%}"
           "code{background:#f3f3f3;padding:0 .2rem}")
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
           f"<title>{html.escape(title)}</title><style>{css}</style></head><body>",
           f"<h1>{html.escape(title)}</h1>"]
    for s in sections:
        out.append(f"<h2>{html.escape(s.title)}</h2>")
        out += [f"<p>{_inline(p)}</p>" for p in s.paragraphs]
        if s.header:
            out.append("<table><thead><tr>" + "".join(f"<th>{_inline(h)}</th>" for h in s.header)
                       + "</tr></thead><tbody>")
            for r in s.rows:
                out.append("<tr>" + "".join(f"<td>{_inline(str(c))}</td>" for c in r) + "</tr>")
            out.append("</tbody></table>")
        for img in s.images:
            out.append(f"<p><img src='{html.escape(img)}' alt='{html.escape(Path(img).stem)}'></p>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(out_dir: Path, title: str, sections: list[Section]) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    md = out_dir / "report.md"
    page = out_dir / "report.html"
    md.write_text(render_markdown(title, sections), encoding="utf-8")
    page.write_text(render_html(title, sections), encoding="utf-8")
    return md, page
