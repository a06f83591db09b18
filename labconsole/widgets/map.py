"""The live lab map: room, obstacles, reflectors, stations, path, robot, uncertainty.

The map itself (walls, obstacles, the expanded outlines on a key, reflectors,
stations) is drawn once per size onto a braille canvas and kept; each frame
copies it and draws what moves on top: the planned path of the current move
(from ``move_started``), the robot's footprint with its heading arrow, the
EKF's 95 % uncertainty ellipse, and an obstacle stop's intrusion point. A
frame is only built when something would look different at the canvas's
resolution, so a robot standing still costs nothing however fast its pose
arrives.

Readable without colour: the robot is an arrow in reverse video, the goal a
reverse ``G``, the intrusion a reverse ``X``, reflectors in use a reverse
``*``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget

from labbot_core.planning.labmap import LabMap
from labconsole.canvas import BrailleCanvas
from labconsole.mapdraw import STYLES, draw_map, heading_glyph, station_code

__all__ = ["ELLIPSE_SCALES", "K95", "LabMapView"]

#: sqrt of the chi-square 95 % quantile for 2 degrees of freedom: the 95 % ellipse
K95 = math.sqrt(5.991464547107979)
#: the ellipse magnifications the operator cycles through
ELLIPSE_SCALES = (1.0, 10.0, 30.0)

_ROBOT = Style(color="magenta", bold=True, reverse=True)
_FOOTPRINT = STYLES["robot"]
_ELLIPSE = Style(color="bright_magenta")
_ALERT = Style(color="red", bold=True, reverse=True, blink=True)
_IN_USE = Style(color="cyan", bold=True, reverse=True)
_TITLE = Style(bold=True)


class LabMapView(Widget):
    """The lab map with the robot on it; feed it with :meth:`set_map` and :meth:`show`."""

    DEFAULT_CSS = """
    LabMapView { width: 1fr; height: 1fr; }
    """

    show_expanded: reactive[bool] = reactive(False)
    ellipse_scale: reactive[float] = reactive(10.0)

    def __init__(self, *, name: str | None = None, id: str | None = None,
                 classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self.lab_map: LabMap | None = None
        self.pose: dict[str, Any] | None = None
        self.path: list[tuple[float, float]] | None = None
        self.alert: tuple[float | None, float | None] | None = None
        self._static: BrailleCanvas | None = None
        self._static_for: tuple[int, int, bool] | None = None
        self._frame_key: tuple[Any, ...] | None = None
        self._strips: list[Strip] = []
        #: frames built so far (the benchmark reads it)
        self.frames = 0

    # -- feeding ---------------------------------------------------------
    def set_map(self, lab_map: LabMap) -> None:
        self.lab_map = lab_map
        self._static = None
        self._rebuild()

    def show(self, *, pose: dict[str, Any] | None = None,
             path: Sequence[tuple[float, float]] | None = None,
             alert: tuple[float | None, float | None] | None = None) -> None:
        """What moves: the EKF pose (x, y, phi, sx, sy, reflectors), the path, the stop."""
        self.pose = pose
        self.path = list(path) if path else None
        self.alert = alert
        self._rebuild()

    def watch_show_expanded(self, _old: bool, _new: bool) -> None:
        self._static = None
        self._rebuild()

    def watch_ellipse_scale(self, _old: float, _new: float) -> None:
        self._rebuild()

    def on_resize(self) -> None:
        self._static = None
        self._rebuild()

    # -- drawing ---------------------------------------------------------
    def title(self) -> Text:
        t = Text("MAP", _TITLE, no_wrap=True, overflow="crop")
        t.append(f" ellipse 95%×{self.ellipse_scale:g}")
        if self.show_expanded and self.lab_map is not None:
            t.append(f" outline+{self.lab_map.robot_radius:g}m")
        if self.lab_map is not None:
            t.append(f" · {self.lab_map.name}")
        t.truncate(max(1, self.size.width), overflow="ellipsis")
        return t

    def _canvas_size(self) -> tuple[int, int]:
        return max(8, self.size.width), max(3, self.size.height - 1)

    def _static_canvas(self) -> BrailleCanvas | None:
        if self.lab_map is None:
            return None
        cols, rows = self._canvas_size()
        key = (cols, rows, bool(self.show_expanded))
        if self._static is None or self._static_for != key:
            self._static = draw_map(self.lab_map, cols, rows, expanded=self.show_expanded)
            self._static_for = key
        return self._static

    def _key(self, base: BrailleCanvas) -> tuple[Any, ...]:
        """Everything a frame depends on, at the canvas's resolution."""
        pose_key: tuple[Any, ...] = ()
        if self.pose is not None:
            x, y = float(self.pose.get("x", 0.0)), float(self.pose.get("y", 0.0))
            res = base.res
            scale = K95 * self.ellipse_scale / res
            pose_key = (base.to_dot(x, y), heading_glyph(float(self.pose.get("phi", 0.0))),
                        round(float(self.pose.get("sx", 0.0)) * scale),
                        round(float(self.pose.get("sy", 0.0)) * scale),
                        tuple(self.pose.get("reflectors") or ()))
        path_key = tuple(base.to_dot(*p) for p in self.path) if self.path else ()
        return (self._static_for, pose_key, path_key, self.alert, self.ellipse_scale)

    def _rebuild(self) -> None:
        base = self._static_canvas()
        if base is None:
            return
        key = self._key(base)
        if key == self._frame_key:
            return
        self._frame_key = key
        canvas = base.copy()
        self._draw_dynamic(canvas)
        # strips straight from the canvas's runs (Textual's Line API): no text layout
        title = self.title()
        self._strips = [Strip(list(title.render(self.app.console)) if self.is_attached
                              else [Segment(title.plain)])]
        self._strips += [Strip([Segment(t, st) for t, st in canvas.row_runs(r)])
                         for r in range(canvas.rows)]
        self.frames += 1
        self.refresh()

    def _draw_dynamic(self, c: BrailleCanvas) -> None:
        lab = self.lab_map
        assert lab is not None
        if self.path:
            c.polyline(self.path, STYLES["path"])
            gx, gy = self.path[-1]
            c.label(gx, gy, "G", STYLES["endpoint"])
        pose = self.pose
        if pose is not None:
            x, y = float(pose.get("x", 0.0)), float(pose.get("y", 0.0))
            in_use = set(pose.get("reflectors") or ())
            for r in lab.reflectors:
                if r.name in in_use:
                    c.label(r.x, r.y, "*", _IN_USE)
            c.ellipse(x, y, lab.robot_radius, lab.robot_radius, 0.0, _FOOTPRINT)
            k = K95 * self.ellipse_scale
            c.ellipse(x, y, k * float(pose.get("sx", 0.0)), k * float(pose.get("sy", 0.0)),
                      0.0, _ELLIPSE)
            c.label(x, y, heading_glyph(float(pose.get("phi", 0.0))), _ROBOT)
        if self.alert is not None and self.alert[0] is not None and self.alert[1] is not None:
            c.label(self.alert[0], self.alert[1], "X", _ALERT)

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        base = self.rich_style
        if y >= len(self._strips):
            return Strip.blank(width, base)
        return self._strips[y].crop_extend(0, width, base).apply_style(base)

    def frame_text(self) -> str:
        """What the map shows now, as plain text (title first)."""
        return "\n".join(s.text for s in self._strips)

    def legend(self) -> Text:
        """The map's key, for the help screen."""
        t = Text()
        t.append("→", _ROBOT)
        t.append(" robot and heading   ")
        t.append("⠶", _ELLIPSE)
        t.append(" EKF 95% ellipse (×scale)   ")
        t.append("*", STYLES["reflector"])
        t.append(" reflector ")
        t.append("*", _IN_USE)
        t.append(" in use\n")
        t.append("⣿", STYLES["obstacle"])
        t.append(" obstacle   ")
        t.append("⠉", STYLES["expanded"])
        t.append(" expanded outline   ")
        t.append("⠒", STYLES["path"])
        t.append(" path ")
        t.append("G", STYLES["endpoint"])
        t.append(" goal   ")
        t.append("X", _ALERT)
        t.append(" obstacle stop\n")
        if self.lab_map is not None:
            t.append("stations: ", STYLES["station"])
            t.append("  ".join(f"{station_code(k)}={s.name}"
                               for k, s in enumerate(self.lab_map.stations)))
        return t
