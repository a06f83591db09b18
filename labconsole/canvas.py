"""A braille-dot canvas for drawing the lab map in a terminal.

Each terminal cell holds a 2 x 4 grid of braille dots, which makes dots about
square in a usual terminal font. Lines and points are drawn in lab metres;
the canvas scales the lab to fit. Labels (single glyphs or short words) are
drawn over the dots, so the map reads in a monochrome terminal too.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence

from rich.style import Style
from rich.text import Span, Text

__all__ = ["BrailleCanvas"]

_DOT_BITS = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))  # [row][col]


class BrailleCanvas:
    """``cols`` x ``rows`` terminal cells showing the lab box ``(x0, y0, x1, y1)``."""

    def __init__(self, cols: int, rows: int, bounds: tuple[float, float, float, float]) -> None:
        self.cols = max(4, cols)
        self.rows = max(2, rows)
        x0, y0, x1, y1 = bounds
        w = max(x1 - x0, 1e-9)
        h = max(y1 - y0, 1e-9)
        # metres per dot, equal in x and y so the map keeps its shape
        self.res = max(w / (self.cols * 2 - 1), h / (self.rows * 4 - 1))
        self.x0 = x0
        self.y1 = y0 + (self.rows * 4 - 1) * self.res  # top of the canvas
        self._bits = [[0] * self.cols for _ in range(self.rows)]
        self._style: list[list[Style | None]] = [[None] * self.cols for _ in range(self.rows)]
        self._labels: dict[tuple[int, int], tuple[str, Style | None]] = {}

    @classmethod
    def fit(cls, cols: int, bounds: tuple[float, float, float, float],
            max_rows: int) -> BrailleCanvas:
        """A canvas ``cols`` wide with just the rows the lab's aspect ratio needs."""
        x0, y0, x1, y1 = bounds
        res = (x1 - x0) / max(1, cols * 2 - 1)
        rows = min(max_rows, math.ceil((y1 - y0) / max(res, 1e-9) / 4) + 1)
        return cls(cols, rows, bounds)

    def copy(self) -> BrailleCanvas:
        """An independent canvas with the same dots, styles and labels (a static layer)."""
        other = BrailleCanvas.__new__(BrailleCanvas)
        other.cols, other.rows, other.res = self.cols, self.rows, self.res
        other.x0, other.y1 = self.x0, self.y1
        other._bits = [row[:] for row in self._bits]
        other._style = [row[:] for row in self._style]
        other._labels = dict(self._labels)
        return other

    def to_dot(self, x: float, y: float) -> tuple[int, int]:
        return (round((x - self.x0) / self.res), round((self.y1 - y) / self.res))

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        dx, dy = self.to_dot(x, y)
        return dx // 2, dy // 4

    def dot(self, dx: int, dy: int, style: Style | None = None) -> None:
        if 0 <= dx < self.cols * 2 and 0 <= dy < self.rows * 4:
            c, r = dx // 2, dy // 4
            self._bits[r][c] |= _DOT_BITS[dy % 4][dx % 2]
            if style is not None:
                self._style[r][c] = style

    def line(self, a: Sequence[float], b: Sequence[float], style: Style | None = None) -> None:
        (ax, ay), (bx, by) = self.to_dot(a[0], a[1]), self.to_dot(b[0], b[1])
        n = max(abs(bx - ax), abs(by - ay), 1)
        for k in range(n + 1):
            self.dot(round(ax + (bx - ax) * k / n), round(ay + (by - ay) * k / n), style)

    def polyline(self, points: Iterable[Sequence[float]], style: Style | None = None,
                 closed: bool = False) -> None:
        pts = list(points)
        for a, b in itertools.pairwise(pts):
            self.line(a, b, style)
        if closed and len(pts) > 2:
            self.line(pts[-1], pts[0], style)

    def fill(self, points: Sequence[Sequence[float]], style: Style | None = None,
             step: int = 1) -> None:
        """Fill a polygon's dots (scanline, even-odd) every ``step`` dots."""
        pts = [self.to_dot(p[0], p[1]) for p in points]
        if len(pts) < 3:
            return
        ys = [p[1] for p in pts]
        for dy in range(max(0, min(ys)), min(self.rows * 4, max(ys) + 1), step):
            yc = dy + 0.5
            xs = []
            for (x1, y1), (x2, y2) in zip(pts, pts[1:] + pts[:1], strict=True):
                if (y1 <= yc < y2) or (y2 <= yc < y1):
                    xs.append(x1 + (yc - y1) * (x2 - x1) / (y2 - y1))
            xs.sort()
            for xa, xb in zip(xs[::2], xs[1::2], strict=False):
                for dx in range(math.ceil(xa), math.floor(xb) + 1, step):
                    self.dot(dx, dy, style)

    def ellipse(self, cx: float, cy: float, a: float, b: float, angle: float = 0.0,
                style: Style | None = None) -> None:
        """The outline of an ellipse: centre, semi-axes ``a`` and ``b`` (m), ``a`` at ``angle``."""
        if not (a > 0 and b > 0):
            return
        # enough vertices that neighbouring ones are about a dot apart
        n = max(8, min(720, math.ceil(2 * math.pi * max(a, b) / self.res)))
        ca, sa = math.cos(angle), math.sin(angle)
        pts = []
        for k in range(n + 1):
            t = 2 * math.pi * k / n
            ex, ey = a * math.cos(t), b * math.sin(t)
            pts.append((cx + ca * ex - sa * ey, cy + sa * ex + ca * ey))
        self.polyline(pts, style)

    def label(self, x: float, y: float, text: str, style: Style | None = None) -> None:
        """Write ``text`` starting at the cell of lab point ``(x, y)``."""
        c, r = self.to_cell(x, y)
        for k, ch in enumerate(text):
            if 0 <= c + k < self.cols and 0 <= r < self.rows:
                self._labels[(c + k, r)] = (ch, style)

    def row_runs(self, r: int) -> list[tuple[str, Style | None]]:
        """Row ``r`` as runs of characters that share a style, left to right."""
        labels = self._labels
        bits_row, style_row = self._bits[r], self._style[r]
        runs: list[tuple[str, Style | None]] = []
        chars: list[str] = []
        run_style: Style | None = None
        for c in range(self.cols):
            lab = labels.get((c, r))
            if lab is not None:
                ch, st = lab
            else:
                bits = bits_row[c]
                ch, st = (chr(0x2800 + bits) if bits else " "), style_row[c]
            if st is not run_style and chars:
                runs.append(("".join(chars), run_style))
                chars = []
            run_style = st
            chars.append(ch)
        if chars:
            runs.append(("".join(chars), run_style))
        return runs

    def rows_text(self) -> list[Text]:
        """One styled line per cell row (runs of one style share a span)."""
        out = []
        for r in range(self.rows):
            spans: list[Span] = []
            parts: list[str] = []
            at = 0
            for text, style in self.row_runs(r):
                if style is not None:
                    spans.append(Span(at, at + len(text), style))
                parts.append(text)
                at += len(text)
            out.append(Text("".join(parts), spans=spans))
        return out

    def to_text(self) -> Text:
        return Text("\n").join(self.rows_text())
