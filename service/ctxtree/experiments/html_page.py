"""The report as one HTML page: contents, real tables, figures and links to its data files.

Renders the small Markdown subset the report's sections are written in (pipe tables,
``- `` bullets, paragraphs, ``code`` and **bold**), so the page needs no Markdown package
and every table is an HTML table a browser lays out (numbers right-aligned).
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from typing import Protocol

_STYLE = (
    "body{font-family:sans-serif;max-width:1400px;margin:auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:.5em 0 1em}"
    "th,td{border:1px solid #d0d7de;padding:3px 8px}th{background:#f6f8fa}"
    "td{white-space:nowrap}.wide{overflow-x:auto}"
    "td.num{text-align:right;font-variant-numeric:tabular-nums}"
    "img{max-width:100%}nav li{margin:2px 0}"
)
_NUMBER = re.compile(r"^[-+]?[\d,]*\.?\d+(e[-+]?\d+)?%?$|^-$")


class PageSection(Protocol):
    """What the page needs of a report section (read-only, as a NamedTuple's fields)."""

    @property
    def title(self) -> str: ...
    @property
    def body(self) -> str: ...
    @property
    def images(self) -> list[str]: ...


def slug(title: str) -> str:
    """The section's anchor id (lower case, runs of other characters as one hyphen)."""
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-") or "section"


def _inline(text: str) -> str:
    out = html.escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(lines: list[str]) -> str:
    head, rows = _cells(lines[0]), [_cells(ln) for ln in lines[2:]]
    th = "".join(f"<th>{_inline(c)}</th>" for c in head)
    body = "".join(
        "<tr>"
        + "".join(
            f"<td class='num'>{_inline(c)}</td>" if _NUMBER.match(c) else f"<td>{_inline(c)}</td>"
            for c in row
        )
        + "</tr>"
        for row in rows
    )
    return (
        f"<div class='wide'><table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>"
    )


def markdown_html(body: str) -> str:
    """HTML of a section body: blocks split on blank lines; tables, bullet lists, paragraphs."""
    parts = []
    for block in re.split(r"\n\s*\n", body.strip()):
        lines = [ln for ln in block.splitlines() if ln.strip()]
        if not lines:
            continue
        if len(lines) >= 2 and lines[0].lstrip().startswith("|") and set(lines[1]) <= set("|-: "):
            parts.append(_table(lines))
        elif all(ln.lstrip().startswith("- ") for ln in lines):
            items = "".join(f"<li>{_inline(ln.lstrip()[2:])}</li>" for ln in lines)
            parts.append(f"<ul>{items}</ul>")
        else:
            parts.append("<p>" + "<br>".join(_inline(ln) for ln in lines) + "</p>")
    return "\n".join(parts)


def page(
    name: str, description: str, sections: Sequence[PageSection], *, files: Sequence[str]
) -> str:
    """The whole page: title, contents (links to each section), sections, data files."""
    esc = html.escape
    toc = "".join(f"<li><a href='#{slug(s.title)}'>{esc(s.title)}</a></li>" for s in sections)
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>ctxtree report: {esc(name)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>ctxtree report: {esc(name)}</h1>",
        f"<p>{_inline(description)}</p>" if description else "",
        f"<nav><h2 id='contents'>Contents</h2><ul>{toc}</ul></nav>",
    ]
    for s in sections:
        parts.append(f"<h2 id='{slug(s.title)}'>{esc(s.title)}</h2>")
        parts.append(markdown_html(s.body))
        parts += [
            f"<figure><img src='{esc(i)}' alt='{esc(i)}'><figcaption>{esc(i)}</figcaption></figure>"
            for i in s.images
        ]
    if files:
        links = "".join(f"<li><a href='{esc(f)}'>{esc(f)}</a></li>" for f in files)
        parts.append(f"<h2 id='files'>Data files</h2><ul>{links}</ul>")
    return "\n".join(p for p in parts if p) + "\n</body></html>\n"
