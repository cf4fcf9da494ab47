"""A small report document (headings, paragraphs, tables, images) rendered to Markdown or HTML.

The HTML page is self-contained: every image is inlined as a base64 data URI.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence, Union


@dataclass
class Heading:
    """A section heading (level 1 to 4)."""

    text: str
    level: int = 2


@dataclass
class Para:
    """A paragraph of plain text (rendered escaped; `code` spans with backticks)."""

    text: str


@dataclass
class Table:
    """A table with a header row; cells are plain text."""

    headers: Sequence[str]
    rows: Sequence[Sequence[object]]
    caption: str = ""


@dataclass
class Image:
    """An image file (PNG or SVG) with a caption; `path` is relative to the report's folder."""

    path: str
    caption: str = ""
    width: int | None = None


@dataclass
class Gallery:
    """Images side by side."""

    images: list[Image] = field(default_factory=list)
    caption: str = ""


Block = Union[Heading, Para, Table, Image, Gallery]


@dataclass
class Document:
    """An ordered list of blocks with a title."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> "Document":
        """Append blocks; returns self."""
        self.blocks.extend(blocks)
        return self


def _md_cell(value: object) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def to_markdown(doc: Document) -> str:
    """The document as GitHub-flavoured Markdown (images linked by relative path)."""
    out = [f"# {doc.title}", ""]
    for b in doc.blocks:
        if isinstance(b, Heading):
            out += ["#" * min(max(b.level, 1), 6) + " " + b.text, ""]
        elif isinstance(b, Para):
            out += [b.text, ""]
        elif isinstance(b, Table):
            if b.caption:
                out += [f"*{b.caption}*", ""]
            out.append("| " + " | ".join(_md_cell(h) for h in b.headers) + " |")
            out.append("|" + "|".join("---" for _ in b.headers) + "|")
            out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
            out.append("")
        elif isinstance(b, Image):
            out += [f"![{b.caption}]({b.path})", ""]
            if b.caption:
                out += [f"*{b.caption}*", ""]
        elif isinstance(b, Gallery):
            out.append(" ".join(f"![{i.caption}]({i.path})" for i in b.images))
            out.append("")
            if b.caption:
                out += [f"*{b.caption}*", ""]
    return "\n".join(out).rstrip() + "\n"


def tables(doc: Document) -> list[dict]:
    """The document's tables as data: its section heading, caption, headers and rows of cells as the Markdown shows them."""
    out, section = [], ""
    for b in doc.blocks:
        if isinstance(b, Heading):
            section = b.text
        elif isinstance(b, Table):
            out.append({"section": section, "caption": b.caption, "headers": [str(h) for h in b.headers],
                        "rows": [[str(c) for c in row] for row in b.rows]})
    return out


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f3f3f3}
figure{margin:.8em 0 1.4em}
figcaption{font-size:.85em;color:#555}
figure img{border:1px solid #ddd}
.gallery{display:flex;flex-wrap:wrap;gap:.6em}
.gallery figure{margin:0}
code{background:#f5f5f5;padding:0 .2em}
"""


def _data_uri(path: Path) -> str:
    mime = {".svg": "image/svg+xml", ".gif": "image/gif"}.get(path.suffix.lower(), "image/png")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _text(s: str) -> str:
    # Backtick spans become <code>; everything else is escaped.
    parts = str(s).split("`")
    return "".join(f"<code>{html.escape(p)}</code>" if i % 2 else html.escape(p) for i, p in enumerate(parts))


def _img(img: Image, base: Path) -> str:
    path = base / img.path
    if not path.exists():
        return f"<p><em>missing image {html.escape(img.path)}</em></p>"
    width = f' width="{img.width}"' if img.width else ' style="max-width:100%"'
    cap = f"<figcaption>{_text(img.caption)}</figcaption>" if img.caption else ""
    return f'<figure><img src="{_data_uri(path)}" alt="{html.escape(img.caption)}"{width}>{cap}</figure>'


def to_html(doc: Document, base: Path) -> str:
    """The document as one self-contained HTML page; image paths are resolved against base."""
    out = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(doc.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(doc.title)}</h1>",
    ]
    for b in doc.blocks:
        if isinstance(b, Heading):
            lvl = min(max(b.level, 1), 6)
            out.append(f"<h{lvl}>{_text(b.text)}</h{lvl}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_text(b.text)}</p>")
        elif isinstance(b, Table):
            cap = f"<caption>{_text(b.caption)}</caption>" if b.caption else ""
            head = "".join(f"<th>{_text(str(h))}</th>" for h in b.headers)
            body = "".join("<tr>" + "".join(f"<td>{_text(str(c))}</td>" for c in row) + "</tr>" for row in b.rows)
            out.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif isinstance(b, Image):
            out.append(_img(b, base))
        elif isinstance(b, Gallery):
            out.append('<div class="gallery">' + "".join(_img(i, base) for i in b.images) + "</div>")
            if b.caption:
                out.append(f"<p><em>{_text(b.caption)}</em></p>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
