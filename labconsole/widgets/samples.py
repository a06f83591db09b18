"""The sample results: a table, and cell density and viability over the cultivation.

The plot is two braille strips over the same time axis (days since the first
sample): cell density on top, viability below, each with its range written
out, so it reads without colour.
"""

from __future__ import annotations

import datetime as dt
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

from rich.style import Style
from rich.text import Text
from textual.containers import Horizontal
from textual.widget import Widget
from textual.widgets import DataTable, Static

from labconsole.canvas import BrailleCanvas

__all__ = ["SamplePlot", "SamplesPanel", "sample_days", "samples_plot"]

_DENSITY = Style(color="green", bold=True)
_VIABILITY = Style(color="cyan", bold=True)


def sample_days(samples: Sequence[Mapping[str, Any]]) -> list[float]:
    """Each sample's time in days since the first.

    The wall time (UTC) when the samples have distinct ones (a cultivation
    outlives the robot's process, whose clock starts at zero each time),
    otherwise the clock time they were taken.
    """
    walls: list[float] = []
    for s in samples:
        try:
            walls.append(dt.datetime.fromisoformat(str(s.get("wall"))).timestamp())
        except (TypeError, ValueError):
            walls = []
            break
    stamps = walls if walls and max(walls) > min(walls) else \
        [float(s.get("t") or 0.0) for s in samples]
    if not stamps:
        return []
    t0 = min(stamps)
    return [(t - t0) / 86400.0 for t in stamps]


def _strip(xs: list[float], ys: list[float], cols: int, rows: int, x1: float,
           style: Style) -> list[Text]:
    lo, hi = min(ys), max(ys)
    if hi - lo < 1e-12:
        lo, hi = lo - 1.0, hi + 1.0
    c = BrailleCanvas(cols, rows, (0.0, 0.0, 1.0, 1.0))
    # the canvas keeps squares; scale the data into its own dot grid instead
    w, h = cols * 2 - 1, rows * 4 - 1
    pts = [(round(x / x1 * w) if x1 > 0 else 0, round((hi - y) / (hi - lo) * h))
           for x, y in zip(xs, ys, strict=True)]
    for (ax, ay), (bx, by) in itertools.pairwise(pts):
        n = max(abs(bx - ax), abs(by - ay), 1)
        for k in range(n + 1):
            c.dot(round(ax + (bx - ax) * k / n), round(ay + (by - ay) * k / n), style)
    for px, py in pts:  # each sample a 2 x 2 blob, the line between them single dots
        for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
            c.dot(min(px + dx, w), min(py + dy, h), style)
    return c.rows_text()


def samples_plot(samples: Sequence[Mapping[str, Any]], cols: int, rows: int) -> Text:
    """Cell density (cells/mL) and viability (%) over days, as text ``cols`` x ``rows``."""
    dens = [(d, float(s["cell_density"])) for d, s in zip(sample_days(samples), samples,
                                                          strict=True)
            if s.get("cell_density") is not None]
    viab = [(d, float(s["viability"])) for d, s in zip(sample_days(samples), samples,
                                                       strict=True)
            if s.get("viability") is not None]
    if not dens and not viab:
        return Text("no samples yet: they appear once the whole sequence has run "
                    "(S starts it)", "dim")
    days = sample_days(samples)
    x1 = max(days) if days else 1.0
    label_w = 9
    plot_cols = max(8, cols - label_w)
    h_each = max(2, (rows - 3) // 2)
    out = Text()
    for title, pts, style, fmt in (
            ("cell density, cells/mL", dens, _DENSITY, "{:.2e}"),
            ("viability, %", viab, _VIABILITY, "{:.1f}")):
        out.append(f"{title}\n", style)
        if not pts:
            out.append("  (none measured)\n", "dim")
            continue
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        lines = _strip(xs, ys, plot_cols, h_each, x1, style)
        for k, line in enumerate(lines):
            lab = fmt.format(max(ys)) if k == 0 else fmt.format(min(ys)) \
                if k == len(lines) - 1 else ""
            out.append(f"{lab:>{label_w - 1}} ")
            out.append_text(line)
            out.append("\n")
    out.append(f"{'':>{label_w - 1}} day 0{'':>{max(1, plot_cols - 12)}}day {x1:.1f}", "dim")
    return out


class SamplePlot(Static):
    """The plot of :func:`samples_plot`, redrawn to its size."""

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.samples: list[dict[str, Any]] = []

    def show(self, samples: list[dict[str, Any]]) -> None:
        self.samples = samples
        self._draw()

    def on_resize(self) -> None:
        self._draw()

    def _draw(self) -> None:
        w, h = self.size.width or 40, self.size.height or 8
        self.update(samples_plot(self.samples, w, h))


class SamplesPanel(Widget):
    """The samples table beside (or, narrow, above) their plot."""

    DEFAULT_CSS = """
    SamplesPanel { height: 1fr; layout: vertical; }
    SamplesPanel > Horizontal { height: 1fr; }
    SamplesPanel DataTable { width: 1fr; height: 1fr; }
    SamplesPanel SamplePlot { width: 1fr; height: 1fr; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.samples: list[dict[str, Any]] = []

    def compose(self):  # noqa: ANN201 - textual's ComposeResult
        with Horizontal():
            yield DataTable(id="samples-table", cursor_type="row")
            yield SamplePlot(id="samples-plot")

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        for col in ("barcode", "taken (UTC)", "cells/mL", "viab. %", "run"):
            table.add_column(col, key=col)

    def focus_table(self) -> None:
        self.query_one(DataTable).focus()

    def show(self, samples: list[dict[str, Any]]) -> None:
        if samples == self.samples:
            return
        self.samples = list(samples)
        table = self.query_one(DataTable)
        table.clear()
        for s in self.samples:
            dens = s.get("cell_density")
            viab = s.get("viability")
            table.add_row(str(s.get("barcode", "")), str(s.get("wall", ""))[:19],
                          f"{dens:.3e}" if dens is not None else "—",
                          f"{viab:.1f}" if viab is not None else "—",
                          str(s.get("run", "")), key=str(s.get("id", len(table.rows))))
        self.query_one(SamplePlot).show(self.samples)
