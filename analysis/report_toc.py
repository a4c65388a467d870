"""The report's table of contents and heading levels: sections get anchors, nested Markdown
(a sweep's sensitivity.md) is moved under its section's heading, and the TOC is built from the
rendered headings themselves, so it cannot miss a section or link to an anchor that is not there."""

from __future__ import annotations

import html
import re

FENCE = re.compile(r"^\s*(```|~~~)")
ATX = re.compile(r"^(#{1,6})(\s+.*)$")
HTML_HEADING = re.compile(r"<h([2-6])>(.*?)</h\1>", re.S)
TOC_TITLE = "Contents"


def nest_headings(markdown: str, top: int) -> str:
    """Markdown whose highest heading becomes level `top`, the others shifted alike (capped at 6)."""
    lines, fenced, levels = markdown.splitlines(), False, []
    for line in lines:
        fenced ^= bool(FENCE.match(line))
        m = None if fenced else ATX.match(line)
        if m:
            levels.append(len(m.group(1)))
    if not levels:
        return markdown
    shift, out, fenced = top - min(levels), [], False
    for line in lines:
        fenced ^= bool(FENCE.match(line))
        m = None if fenced else ATX.match(line)
        out.append("#" * min(6, len(m.group(1)) + shift) + m.group(2) if m else line)
    return "\n".join(out) + ("\n" if markdown.endswith("\n") else "")


def anchor(text: str, taken: set[str]) -> str:
    """A unique id from a heading's text (lower case, words joined by '-')."""
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    name, k = base, 1
    while name in taken:
        k += 1
        name = f"{base}-{k}"
    taken.add(name)
    return name


def _nested_list(entries: list[tuple[int, str, str]], item) -> list[str]:
    """Indented list lines of (level, id, text) entries; `item` formats one entry."""
    top = min(level for level, _, _ in entries)
    return [item(level - top, ident, text) for level, ident, text in entries]


def html_with_toc(page: str) -> str:
    """report.html with an id on every h2-h6 and a nested contents list right after the h1."""
    taken: set[str] = set()
    entries: list[tuple[int, str, str]] = []

    def add_id(m: re.Match) -> str:
        text = html.unescape(re.sub(r"<[^>]+>", "", m.group(2))).strip()
        ident = anchor(text, taken)
        entries.append((int(m.group(1)), ident, m.group(2)))
        return f'<h{m.group(1)} id="{ident}">{m.group(2)}</h{m.group(1)}>'

    page = HTML_HEADING.sub(add_id, page)
    if not entries:
        return page
    # nested lists: a deeper entry opens a <ul> inside the open <li>; a shallower one closes them
    parts, depth = [], 0
    top = min(level for level, _, _ in entries)
    for level, ident, inner in entries:
        d = level - top + 1
        if d > depth:
            parts.append("<ul>" * (d - depth))
        else:
            parts.append("</li>" + "</ul></li>" * (depth - d))
        depth = d
        parts.append(f'<li><a href="#{ident}">{inner}</a>')
    parts.append("</li>" + "</ul></li>" * (depth - 1) + "</ul>")
    toc = f'<nav id="contents"><h2>{TOC_TITLE}</h2>{"".join(parts)}</nav>'
    return re.sub(r"(</h1>)", lambda m: m.group(1) + "\n" + toc, page, count=1)


def markdown_with_toc(text: str) -> str:
    """report.md with an explicit `<a id>` before every ## .. ###### heading and a contents list
    after the title (explicit ids: viewers differ in how they derive anchors from headings)."""
    taken: set[str] = set()
    entries, out, fenced = [], [], False
    for line in text.splitlines():
        fenced ^= bool(FENCE.match(line))
        m = None if fenced else ATX.match(line)
        if m and len(m.group(1)) >= 2:
            title = m.group(2).strip()
            ident = anchor(html.unescape(title), taken)
            entries.append((len(m.group(1)), ident, title))
            out.append(f'<a id="{ident}"></a>')
        out.append(line)
    if not entries:
        return text
    toc = (
        [f"## {TOC_TITLE}", ""]
        + _nested_list(entries, lambda d, ident, title: f"{'  ' * d}- [{title}](#{ident})")
        + [""]
    )
    first = next((i for i, line in enumerate(out) if line.startswith("# ")), -1)
    out[first + 1 : first + 1] = [""] + toc
    return "\n".join(out) + "\n"
