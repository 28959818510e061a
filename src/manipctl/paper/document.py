"""A minimal document model rendered to Markdown and to self-contained HTML.

One list of blocks is the single source of both renderings, so they cannot disagree. Every
heading gets an anchor (the same id in both: GitHub's way of naming one, made unique), and a
table of contents links to them: where a ``Contents`` block stands, else before the first
section heading of a document with at least ``TOC_MIN`` of them. Images are files next to
the Markdown; the HTML embeds them as data URIs. An ``Interactive`` figure (a Plotly figure's
JSON) is drawn in the HTML by the library its caller hands ``to_html`` (``scripts``).

Layer: ``manipctl.paper``, its bottom; imports only the standard library. Used by the report
and its tables.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Bullets:
    items: tuple


@dataclass(frozen=True)
class Table:
    header: tuple
    rows: tuple


@dataclass(frozen=True)
class Image:
    path: str        # relative to the document's directory
    caption: str = ""


@dataclass(frozen=True)
class Interactive:
    """A zoomable figure: ``spec``, a Plotly figure's JSON, drawn by plotly.js in the HTML
    (which ``to_html``'s ``scripts`` must then bring); in Markdown its caption and where it
    is (the static figures stand beside it)."""
    spec: str
    caption: str = ""


@dataclass(frozen=True)
class Contents:
    """The table of contents: links to every heading of ``levels`` below it."""
    title: str = "Contents"
    levels: tuple = (2, 3, 4)


#: a document with fewer section headings than this gets no automatic table of contents
TOC_MIN = 4
MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg",
        ".jpeg": "image/jpeg", ".gif": "image/gif"}


def slug(text: str) -> str:
    """GitHub's anchor of a heading: the text without its Markdown marks, lower case,
    punctuation other than '-' and '_' dropped, spaces as '-'."""
    plain = re.sub(r"[*`]", "", str(text)).strip().lower()
    return re.sub(r"[^\w\- ]", "", plain).replace(" ", "-")


def _with_contents(blocks) -> tuple[list, dict]:
    """The blocks with the table of contents in place, and each Heading's anchor (by its
    position in the returned list)."""
    blocks = list(blocks)
    if not any(isinstance(b, Contents) for b in blocks):
        sections = [i for i, b in enumerate(blocks) if isinstance(b, Heading) and b.level > 1]
        if len(sections) >= TOC_MIN:
            blocks.insert(sections[0], Contents())
    anchors, seen = {}, {}
    for i, b in enumerate(blocks):
        if isinstance(b, Heading):
            base = slug(b.text) or "section"
            n = seen.get(base, 0)
            seen[base] = n + 1
            anchors[i] = base if n == 0 else f"{base}-{n}"    # GitHub's suffixes
    return blocks, anchors


def _entries(blocks, anchors, start: int, contents: Contents):
    """(depth, text, anchor) of the headings after ``start`` that the contents list; a
    depth is at most one more than the one before (no level of nesting is skipped)."""
    levels = sorted(contents.levels)
    out, depth = [], -1
    for i, b in enumerate(blocks):
        if i > start and isinstance(b, Heading) and b.level in levels:
            depth = min(levels.index(b.level), depth + 1)
            out.append((depth, b.text, anchors[i]))
    return out


def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks) -> str:
    blocks, anchors = _with_contents(blocks)
    out = []
    for i, b in enumerate(blocks):
        if isinstance(b, Heading):
            # a section's anchor written out: renderers disagree on how they number
            # repeated headings (the title, which nothing links to, keeps the renderer's)
            anchor = f'<a id="{anchors[i]}"></a>\n\n' if b.level > 1 else ""
            out.append(anchor + "#" * b.level + " " + b.text)
        elif isinstance(b, Contents):
            items = [f"{'    ' * depth}- [{text}](#{anchor})"
                     for depth, text, anchor in _entries(blocks, anchors, i, b)]
            out.append(f"**{b.title}**\n\n" + "\n".join(items))
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, Table):
            lines = ["| " + " | ".join(_md_cell(h) for h in b.header) + " |",
                     "|" + "|".join("---" for _ in b.header) + "|"]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
            out.append("\n".join(lines))
        elif isinstance(b, Image):
            out.append(f"![{b.caption}]({b.path})" + (f"\n\n*{b.caption}*" if b.caption else ""))
        elif isinstance(b, Interactive):
            out.append(f"*Zoomable in report.html: {b.caption}*")
        else:
            raise TypeError(f"unknown block {b!r}")
    return "\n\n".join(out) + "\n"


_INLINE = [(re.compile(r"\*\*(.+?)\*\*"), r"<strong>\1</strong>"),
           (re.compile(r"`([^`]+)`"), r"<code>\1</code>"),
           (re.compile(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])"), r"<em>\1</em>")]


def inline_html(text) -> str:
    s = html.escape(str(text), quote=False)
    for pattern, repl in _INLINE:
        s = pattern.sub(repl, s)
    return s


CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}
td,th{border:1px solid #bbb;padding:0.3em 0.5em;vertical-align:top}th{background:#eee}
img{max-width:100%}figure{margin:1em 0}figcaption{font-style:italic;color:#555}
code,pre{background:#f4f4f4}pre{padding:0.6em;overflow-x:auto}
nav.toc{background:#f7f7f7;border:1px solid #ddd;padding:0.5em 1.2em;margin:1em 0}
nav.toc ul{margin:0.2em 0;padding-left:1.2em}nav.toc>ul{padding-left:0.4em}
h1,h2,h3,h4{scroll-margin-top:0.5em}a.anchor{color:#bbb;text-decoration:none;
margin-left:0.3em;visibility:hidden}h1:hover a.anchor,h2:hover a.anchor,h3:hover a.anchor,
h4:hover a.anchor{visibility:visible}div.interactive{width:100%;min-height:300px}
@media print{div.interactive{display:none}}"""
#: what draws every ``Interactive`` of a page once plotly.js is loaded: each figure's JSON
#: from its script element; ``window.manipctlPlots`` resolves when all are drawn
DRAW = """window.manipctlPlots=Promise.all(Array.from(
document.querySelectorAll('div.interactive')).map(function(div){
var fig=JSON.parse(document.getElementById(div.id+'-data').textContent);
return Plotly.newPlot(div,fig.data,fig.layout,{responsive:true,displaylogo:false});}));"""


def _toc_html(entries) -> str:
    """Nested lists of links (depth 0, 1, ...), each deeper run inside its parent item."""
    out, depth = [], -1
    for d, text, anchor in entries:
        if d > depth:
            out.append("<ul>")
        else:
            out.append("</li>" + "</ul></li>" * (depth - d))
        out.append(f'<li><a href="#{anchor}">{inline_html(text)}</a>')
        depth = d
    if depth >= 0:
        out.append("</li>" + "</ul></li>" * depth + "</ul>")
    return "".join(out)


def _script(text: str) -> str:
    """``text`` safe inside a <script> element: no "</script" closes it early ("<\\/" is
    the same in a JavaScript string or regular expression and in JSON)."""
    return re.sub(r"</(?=script)", r"<\\/", text, flags=re.IGNORECASE)


def to_html(blocks, base: Path, title: str = "report", scripts=()) -> str:
    """Self-contained HTML: every image read from ``base / path`` and embedded; ``scripts``
    (JavaScript sources, e.g. plotly.js for ``Interactive`` blocks) embedded once each in
    the head. An ``Interactive`` block without them is a ValueError."""
    blocks, anchors = _with_contents(blocks)
    if any(isinstance(b, Interactive) for b in blocks) and not scripts:
        raise ValueError("an interactive figure needs its library's script (scripts=)")
    body = []
    plots = 0
    for i, b in enumerate(blocks):
        if isinstance(b, Heading):
            a = anchors[i]
            body.append(f'<h{b.level} id="{a}">{inline_html(b.text)}'
                        f'<a class="anchor" href="#{a}" aria-label="link to this section">'
                        f'#</a></h{b.level}>')
        elif isinstance(b, Contents):
            body.append(f'<nav class="toc" aria-label="{html.escape(b.title)}">'
                        f"<strong>{inline_html(b.title)}</strong>"
                        f"{_toc_html(_entries(blocks, anchors, i, b))}</nav>")
        elif isinstance(b, Para):
            body.append(f"<p>{inline_html(b.text)}</p>")
        elif isinstance(b, Bullets):
            body.append("<ul>" + "".join(f"<li>{inline_html(i)}</li>" for i in b.items)
                        + "</ul>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{inline_html(h)}</th>" for h in b.header)
            rows = "".join("<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in row)
                           + "</tr>" for row in b.rows)
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif isinstance(b, Image):
            path = Path(base) / b.path
            mime = MIME.get(path.suffix.lower())
            if mime is None:
                raise ValueError(f"{b.path}: a browser cannot show this image "
                                 f"(expected one of {', '.join(MIME)})")
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            cap = f"<figcaption>{inline_html(b.caption)}</figcaption>" if b.caption else ""
            body.append(f'<figure><img alt="{html.escape(b.caption)}" '
                        f'src="data:{mime};base64,{data}">{cap}</figure>')
        elif isinstance(b, Interactive):
            plots += 1
            cap = f"<figcaption>{inline_html(b.caption)}</figcaption>" if b.caption else ""
            body.append(f'<figure><div class="interactive" id="plot-{plots}"></div>'
                        f'<script type="application/json" id="plot-{plots}-data">'
                        f"{_script(b.spec)}</script>{cap}</figure>")
        else:
            raise TypeError(f"unknown block {b!r}")
    head = "".join(f"<script>{_script(js)}</script>" for js in scripts)
    if plots:
        body.append(f"<script>{DRAW}</script>")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style>{head}</head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")
