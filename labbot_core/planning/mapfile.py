"""Read a lab map from its TOML file, checking everything and reporting every problem.

The format (metres and degrees)::

    [lab]
    name = "Cultivation lab"
    robot_radius = 0.45          # radius of a circle around the robot
    arc_sides = 16               # optional: sides of the circle's circumscribed polygon

    [room]
    outline = [[0, 0], [12, 0], [12, 8], [0, 8]]

    [[obstacle]]
    name = "island_bench"
    kind = "bench"               # optional, free text
    outline = [[4, 3.3], [8, 3.3], [8, 4.5], [4, 4.5]]

    [[reflector]]
    name = "R01"
    position = [0.0, 2.0]
    sigma = 0.005                # survey uncertainty, 1 sigma, metres
    on = "west wall"             # optional, free text

    [[station]]
    name = "sampler"
    device = "sampler"           # optional, defaults to the name
    pose = [2.0, 1.6, 90.0]      # x, y, heading in degrees

Problems are collected (syntax, unknown keys, missing or mistyped values,
degenerate or self-intersecting polygons, duplicate names, things outside the
room, docking poses inside an expanded obstacle) and raised together as one
:class:`~labbot_core.errors.MapError`, each with its line.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from labbot_core.errors import InputError, MapError, Problem
from labbot_core.planning.labmap import DEVICE_KINDS, LabMap, Obstacle, Reflector, Station
from labbot_core.tomlsource import PathPart, TomlSource, load_toml, parse_toml

__all__ = ["load_map", "parse_map"]

_TOP = {"lab", "room", "obstacle", "reflector", "station"}
_KEYS = {
    "lab": {"name", "robot_radius", "arc_sides"},
    "room": {"outline"},
    "obstacle": {"name", "kind", "outline"},
    "reflector": {"name", "position", "sigma", "on"},
    "station": {"name", "device", "pose"},
}
#: largest coordinate (m) a map may hold: no lab is larger, and far beyond it the expansion
#: of the obstacles by the robot's radius overflows (found by fuzzing, 1e300 m)
MAX_COORDINATE = 10_000.0
_VALIDITY_AT = re.compile(r"\[([-0-9.eE+]+) ([-0-9.eE+]+)\]")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


class _Checker:
    def __init__(self, src: TomlSource) -> None:
        self.src = src
        self.problems: list[Problem] = []

    def add(self, path: tuple[PathPart, ...], message: str) -> None:
        self.problems.append(self.src.problem(path, message))

    def table(self, value: Any, path: tuple[PathPart, ...], allowed: set[str],
              what: str) -> dict[str, Any] | None:
        if not isinstance(value, dict):
            self.add(path, f"{what} must be a table")
            return None
        for key in value:
            if key not in allowed:
                self.add((*path, key), f"unknown key '{key}' in {what} "
                                       f"(expected: {', '.join(sorted(allowed))})")
        return value

    def required(self, table: dict[str, Any], key: str, path: tuple[PathPart, ...],
                 what: str) -> Any:
        if key not in table:
            self.add(path, f"{what} has no '{key}'")
            return None
        return table[key]

    def string(self, value: Any, path: tuple[PathPart, ...], what: str) -> str | None:
        if not isinstance(value, str) or not value.strip():
            self.add(path, f"{what}: expected a non-empty string, got {value!r}")
            return None
        return value

    def number(self, value: Any, path: tuple[PathPart, ...], what: str,
               ok: Callable[[float], bool] = lambda v: True, expect: str = "a number"
               ) -> float | None:
        if not _is_number(value) or not ok(float(value)):
            self.add(path, f"{what}: expected {expect}, got {value!r}")
            return None
        return float(value)

    def numbers(self, value: Any, n: int, path: tuple[PathPart, ...], what: str,
                expect: str, coordinates: int = 0) -> list[float] | None:
        """``n`` numbers, the first ``coordinates`` of them within :data:`MAX_COORDINATE`."""
        if not isinstance(value, list) or len(value) != n or not all(map(_is_number, value)):
            self.add(path, f"{what}: expected {expect}, got {value!r}")
            return None
        if not self.within(value[:coordinates], path, what):
            return None
        return [float(v) for v in value]

    def within(self, xy: list[Any], path: tuple[PathPart, ...], what: str) -> bool:
        if all(abs(v) <= MAX_COORDINATE for v in xy):
            return True
        self.add(path, f"{what}: coordinates must be within +-{MAX_COORDINATE:g} m, "
                       f"got {xy!r}")
        return False

    def polygon(self, value: Any, path: tuple[PathPart, ...], what: str) -> Polygon | None:
        if not isinstance(value, list) or len(value) < 3:
            self.add(path, f"{what}: expected a list of at least 3 [x, y] points")
            return None
        pts: list[tuple[float, float]] = []
        ok = True
        for i, v in enumerate(value):
            if not (isinstance(v, list) and len(v) == 2 and all(map(_is_number, v))):
                self.add((*path, i), f"{what}: point {i + 1} must be [x, y] in metres, "
                                     f"got {v!r}")
                ok = False
                continue
            if not self.within(v, (*path, i), f"{what}: point {i + 1}"):
                ok = False
                continue
            pts.append((float(v[0]), float(v[1])))
        if not ok:
            return None
        if len(pts) > 3 and pts[0] == pts[-1]:
            pts.pop()  # an explicitly closed ring
        for i in range(len(pts)):
            if pts[i] == pts[i - 1]:
                self.add((*path, i), f"{what}: point {i + 1} repeats the point before it "
                                     f"({pts[i][0]:g}, {pts[i][1]:g})")
                return None
        poly = Polygon(pts)
        if len(pts) < 3 or poly.convex_hull.area <= 1e-9:
            self.add(path, f"{what}: degenerate polygon (no area)")
            return None
        if not poly.is_valid:
            reason = explain_validity(poly)
            m = _VALIDITY_AT.search(reason)
            at = f" near ({float(m.group(1)):.3f}, {float(m.group(2)):.3f})" if m else ""
            self.add(path, f"{what}: self-intersecting polygon{at}")
            return None
        return orient(poly, 1.0)

    def array_of_tables(self, data: dict[str, Any], key: str) -> list[tuple[int, dict]]:
        items = data.get(key, [])
        if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
            self.add((key,), f"'{key}' must be written as [[{key}]] tables")
            return []
        return [(i, t) for i, t in enumerate(items)
                if self.table(t, (key, i), _KEYS[key], f"[[{key}]] {i + 1}") is not None]


def _check(src: TomlSource) -> tuple[LabMap | None, list[Problem]]:
    c = _Checker(src)
    data = src.data
    for key in data:
        if key not in _TOP:
            c.add((key,), f"unknown table or key '{key}' (expected: "
                          f"{', '.join(sorted(_TOP))})")
    lab = c.table(data.get("lab"), ("lab",), _KEYS["lab"], "[lab]") if "lab" in data else None
    if "lab" not in data:
        c.add((), "no [lab] table (it gives the robot_radius)")
    name = "lab"
    radius: float | None = None
    sides = 16
    if lab is not None:
        if "name" in lab:
            name = c.string(lab["name"], ("lab", "name"), "lab.name") or name
        r = c.required(lab, "robot_radius", ("lab",), "[lab]")
        if r is not None:
            radius = c.number(r, ("lab", "robot_radius"), "lab.robot_radius",
                              lambda v: 0.0 < v <= 5.0, "a radius in metres above 0, at most 5")
        if "arc_sides" in lab:
            s = lab["arc_sides"]
            if isinstance(s, int) and not isinstance(s, bool) and 8 <= s <= 128 and s % 4 == 0:
                sides = s
            else:
                c.add(("lab", "arc_sides"), f"lab.arc_sides: expected a multiple of 4 from 8 "
                                            f"to 128, got {s!r}")

    room: Polygon | None = None
    if "room" not in data:
        c.add((), "no [room] table (it gives the room outline)")
    else:
        rt = c.table(data["room"], ("room",), _KEYS["room"], "[room]")
        if rt is not None:
            outline = c.required(rt, "outline", ("room",), "[room]")
            if outline is not None:
                room = c.polygon(outline, ("room", "outline"), "room outline")

    names: dict[str, dict[str, int]] = {"obstacle": {}, "reflector": {}, "station": {}}

    def unique(kind: str, i: int, value: Any) -> str | None:
        n = c.string(value, (kind, i, "name"), f"{kind} name")
        if n is None:
            return None
        first = names[kind].get(n)
        if first is not None:
            c.add((kind, i, "name"), f"duplicate {kind} name '{n}' (first at line "
                                     f"{src.line(kind, first)})")
            return None
        names[kind][n] = i
        return n

    obstacles: list[Obstacle] = []
    for i, t in c.array_of_tables(data, "obstacle"):
        what = f"obstacle {t.get('name', i + 1)!s}"
        n = unique("obstacle", i, c.required(t, "name", ("obstacle", i), f"[[obstacle]] {i + 1}"))
        kind = c.string(t["kind"], ("obstacle", i, "kind"), f"{what} kind") if "kind" in t else ""
        outline = c.required(t, "outline", ("obstacle", i), what)
        poly = c.polygon(outline, ("obstacle", i, "outline"), what) if outline is not None else None
        if poly is not None and room is not None and poly.difference(room).area > 1e-9:
            c.add(("obstacle", i, "outline"), f"{what} lies partly outside the room")
        if n is not None and poly is not None:
            obstacles.append(Obstacle(n, kind or "", poly, src.line("obstacle", i)))

    reflectors: list[Reflector] = []
    for i, t in c.array_of_tables(data, "reflector"):
        what = f"reflector {t.get('name', i + 1)!s}"
        n = unique("reflector", i,
                   c.required(t, "name", ("reflector", i), f"[[reflector]] {i + 1}"))
        pos = c.required(t, "position", ("reflector", i), what)
        xy = c.numbers(pos, 2, ("reflector", i, "position"), f"{what} position",
                       "[x, y] in metres", coordinates=2) if pos is not None else None
        sig = c.required(t, "sigma", ("reflector", i), what)
        sigma = c.number(sig, ("reflector", i, "sigma"), f"{what} sigma",
                         lambda v: 0.0 < v <= 0.5, "a survey uncertainty in metres above 0, "
                         "at most 0.5") if sig is not None else None
        on = c.string(t["on"], ("reflector", i, "on"), f"{what} on") if "on" in t else ""
        if xy is not None and room is not None and room.distance(Point(xy)) > 1e-6:
            c.add(("reflector", i, "position"), f"{what} is outside the room")
        elif xy is not None:
            inside = next((o.name for o in obstacles if o.polygon.contains(Point(xy))), None)
            if inside is not None:
                c.add(("reflector", i, "position"), f"{what} is inside obstacle {inside} (a "
                                                    "post stands in front of a face)")
        if n is not None and xy is not None and sigma is not None:
            reflectors.append(Reflector(n, xy[0], xy[1], sigma, on or "",
                                        src.line("reflector", i)))

    stations: list[Station] = []
    poses: list[tuple[int, Station]] = []
    for i, t in c.array_of_tables(data, "station"):
        what = f"station {t.get('name', i + 1)!s}"
        n = unique("station", i, c.required(t, "name", ("station", i), f"[[station]] {i + 1}"))
        device = t.get("device", n)
        if device is not None and device not in DEVICE_KINDS:
            c.add(("station", i, "device" if "device" in t else "name"),
                  f"{what}: unknown device '{device}' (expected one of "
                  f"{', '.join(DEVICE_KINDS)})")
            device = None
        pose = c.required(t, "pose", ("station", i), what)
        p = c.numbers(pose, 3, ("station", i, "pose"), f"{what} pose",
                      "[x, y, heading] in metres and degrees",
                      coordinates=2) if pose is not None else None
        if n is not None and device is not None and p is not None:
            st = Station(n, device, p[0], p[1], math.radians(p[2]), src.line("station", i))
            stations.append(st)
            poses.append((i, st))

    if room is None or radius is None or c.problems:
        return None, c.problems
    lab_map = LabMap(name=name, room=room, robot_radius=radius, obstacles=tuple(obstacles),
                     reflectors=tuple(reflectors), stations=tuple(stations), arc_sides=sides,
                     file=src.file)
    if lab_map.free_space.is_empty:
        c.add(("room", "outline"), f"the room leaves no free space for a robot of radius "
                                   f"{radius:g} m")
    for i, st in poses:
        blocked = lab_map.blocker(st.x, st.y)
        if blocked is not None:
            what, dist = blocked
            if what == "outside the room":
                msg = "is outside the room"
            else:
                msg = (f"is inside the expanded obstacle '{what}' (robot radius {radius:g} m; "
                       f"free space is {dist:.3f} m away)")
            c.add(("station", i, "pose"), f"docking pose of station {st.name} {msg}")
    return (None if c.problems else lab_map), c.problems


def parse_map(text: str, file: str = "<map>") -> LabMap:
    """Parse map TOML ``text``; raises :class:`MapError` listing every problem."""
    try:
        src = parse_toml(text, file)
    except InputError as exc:
        raise MapError(exc.problems) from None
    return _from_source(src)


def load_map(path: str | Path) -> LabMap:
    """Read a lab map file; raises :class:`MapError` listing every problem."""
    try:
        src = load_toml(path)
    except InputError as exc:
        raise MapError(exc.problems) from None
    return _from_source(src)


def _from_source(src: TomlSource) -> LabMap:
    lab_map, problems = _check(src)
    if lab_map is None:
        raise MapError(problems)
    shapely.prepare(lab_map.room)
    return lab_map
