"""The console's screen as plain text lines, from Textual's SVG screenshot.

``App.export_screenshot()`` is the public way to see what a headless app
shows; :func:`svg_lines` turns it back into one string per terminal row
(each text run placed at its column), which tests compare structurally and
the benchmark searches for a change.
"""

from __future__ import annotations

import html
import re

from textual.app import App

__all__ = ["screen_lines", "svg_lines"]

_TEXT = re.compile(r'<text class="[^"]*" x="([\d.]+)" y="[\d.]+" textLength="([\d.]+)" '
                   r'clip-path="url\(#[^)]*-line-(\d+)\)">(.*?)</text>', re.S)
#: Rich's SVG export: a cell is 0.61 of the 20 px font wide
_CELL = 12.2


def svg_lines(svg: str) -> list[str]:
    """The rows of an SVG screenshot exported by Rich/Textual, as plain text."""
    rows: dict[int, dict[int, str]] = {}
    for m in _TEXT.finditer(svg):
        col = round(float(m.group(1)) / _CELL)
        text = html.unescape(m.group(4)).replace("\xa0", " ").replace("\n", "")
        row = rows.setdefault(int(m.group(3)), {})
        for k, ch in enumerate(text):
            row[col + k] = ch
    out = []
    for r in range(max(rows) + 1 if rows else 0):
        cells = rows.get(r, {})
        width = max(cells) + 1 if cells else 0
        out.append("".join(cells.get(c, " ") for c in range(width)).rstrip())
    return out


def screen_lines(app: App[object]) -> list[str]:
    """What a running (e.g. headless) app shows now, one string per row."""
    return svg_lines(app.export_screenshot())
