"""Casting laser beams against the lab map: walls, obstacles, reflector posts, people.

What an LMS-200 on the simulated platform sees. The static scene (room walls,
every obstacle polygon) is turned into directed segments (*faces*) once, each
with the solid side on its left, so a beam from free space can only hit a face
from its right. Circles are the retro-reflector marks (the paper's landmarks:
cylinders of a given diameter centred at the map's reflector positions) and
the dynamic obstacles (people), given per scan as ``(x, y, radius)``. A beam
returns the range to the nearest surface it meets and whether that surface is
a reflector; beyond ``max_range`` there is no echo (NaN). A reflector behind an
obstacle or another post is not seen. A surface is seen from outside only: a
face with the beam's origin on its solid side, a circle around the origin, are
not.

Beam origins may differ per beam (a moving platform): ``x``, ``y``, ``phi`` may
be arrays as long as ``bearings``; the cast is exact per beam.
:meth:`LaserScene.cast_sweep` is the same for a sweep given by a few poses and
interpolation weights (the emulator's form).

The tests, per beam from ``o`` along ``d`` (``a x b = ax by - ay bx``): a face
from ``p`` along ``e`` is hit where ``g = e x d > 0`` (the beam heads for its
front), ``0 <= h <= g`` with ``h = d x (p - o)`` (it crosses the face's line
within the face) and ``s = e x (p - o) > 0`` (ahead), at range ``s / g``; a
circle around ``c`` of radius ``r`` is entered at ``d . (c - o) - sqrt(r^2 -
e^2)`` with ``e = d x (c - o)``, where that is real and ahead.

How it is made cheap (a scan is 181 or 361 beams against ~80 faces and ~30
posts, 150 scans per simulated second): compiled loops (numba, cached on disk
like the EKF's kernels). Per scan each face and post is first placed from the
sweep's central origin: its line's distance (a face with every origin on its
solid side, or beyond the range, or wholly behind the fan of beams, is
skipped) and the interval of bearings it can occupy, widened for the spread
of the beams' origins (``asin(spread / distance)``) and of their headings.
With evenly spaced bearings (a scanner's) only the beams in that interval,
and one either side, get the exact test, so a scan costs about as many exact
tests as there are beams that meet something; other bearings test every
beam. Beam directions come from the bearings' cosines and sines and a short
series in each beam's heading offset from the middle beam's. A scan from a
single origin is also remembered (a platform standing still casts the same
static scene again and again; people are cast on top of it).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple

import numpy as np
from numba import njit
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from labbot_core.planning import LabMap

__all__ = ["MAX_RANGE", "Circle", "LaserScene"]

#: longest range of an LMS-200 in mm units with 13 range bits (m)
MAX_RANGE = 8.191

Circle = tuple[float, float, float]

#: static casts from one origin that are remembered (a few poses: two scanners standing)
_STATIC_CACHE = 8
_TWO_PI = 2.0 * math.pi
#: slack of the conservative placement (rad, m); far above the rounding of the tests
_EPS = 1e-9


class _Bearings(NamedTuple):
    """A scan's bearings, ready for the compiled loops."""

    key: bytes
    cos: np.ndarray
    sin: np.ndarray
    step: float         # evenly spaced ascending bearings: their step; else 0
    lo: float           # the smallest bearing
    hi: float           # the largest bearing


def _rings(poly: Polygon, solid_inside: bool) -> list[np.ndarray]:
    """The polygon's rings as point arrays, directed so that the solid is on the left."""
    p = orient(poly, 1.0)  # exterior counter-clockwise, holes clockwise
    rings = [np.asarray(p.exterior.coords)] + [np.asarray(r.coords) for r in p.interiors]
    # counter-clockwise exterior: its inside is on the left; holes: their outside is
    if not solid_inside:
        rings = [r[::-1] for r in rings]
    return rings


def _segments(lab_map: LabMap) -> np.ndarray:
    """(m, 4) array of segments ``(px, py, ex, ey)``: start point and direction."""
    rings = _rings(lab_map.room, solid_inside=False)
    for o in lab_map.obstacles:
        rings += _rings(o.polygon, solid_inside=True)
    parts = []
    for r in rings:
        start = r[:-1]
        d = r[1:] - r[:-1]
        keep = np.hypot(d[:, 0], d[:, 1]) > 1e-12
        parts.append(np.hstack([start[keep], d[keep]]))
    return np.vstack(parts) if parts else np.zeros((0, 4))


# -- compiled loops ---------------------------------------------------------------------

@njit(cache=True)
def _even_step(b: np.ndarray) -> float:
    """The step of evenly spaced ascending bearings spanning less than a turn, else 0."""
    n = b.shape[0]
    if n < 2:
        return 0.0
    step = (b[n - 1] - b[0]) / (n - 1)
    if not step > 0.0 or b[n - 1] - b[0] >= _TWO_PI - 1e-6:
        return 0.0
    for i in range(n):
        if abs(b[i] - (b[0] + i * step)) > 1e-9:
            return 0.0
    return step


@njit(cache=True)
def _directions(phis: np.ndarray, cb: np.ndarray, sb: np.ndarray, cs: np.ndarray,
                sn: np.ndarray) -> None:
    """``cs, sn``: cosine and sine of ``phis + b`` from those of the bearings (``cb, sb``)
    and of the headings, which differ little from the middle beam's (short series,
    exact to the last bits below 0.02 rad)."""
    n = phis.shape[0]
    ref = phis[n // 2]
    c0, s0 = math.cos(ref), math.sin(ref)
    for i in range(n):
        d = phis[i] - ref
        if d == 0.0:
            cp, sp = c0, s0
        else:
            if abs(d) < 0.02:
                d2 = d * d
                sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0)
                                                     * (1.0 - d2 * (1.0 / 42.0))))
                cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)
                                                                   * (1.0 - d2 * (1.0 / 56.0))))
            else:
                cd, sd = math.cos(d), math.sin(d)
            cp = c0 * cd - s0 * sd
            sp = s0 * cd + c0 * sd
        cs[i] = cp * cb[i] - sp * sb[i]
        sn[i] = sp * cb[i] + cp * sb[i]


@njit(cache=True)
def _interpolate(knots: np.ndarray, weights: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                 phis: np.ndarray) -> None:
    """Per-beam origin and heading: ``knots @ weights``."""
    k = knots.shape[1]
    for i in range(weights.shape[1]):
        x = y = p = 0.0
        for j in range(k):
            w = weights[j, i]
            x += knots[0, j] * w
            y += knots[1, j] * w
            p += knots[2, j] * w
        xs[i], ys[i], phis[i] = x, y, p


@njit(cache=True)
def _beams(lo: float, width: float, b0: float, step: float,
           n: int) -> tuple[int, int, int, int]:
    """Index ranges ``[i0, i1)`` and ``[j0, j1)`` of the beams whose bearings lie in
    ``[lo, lo + width]`` modulo a turn (bearings ``b0 + i step``; one beam of slack
    either side). Every beam when ``step`` is 0 or the interval is a whole turn."""
    if step == 0.0 or width >= _TWO_PI - 1e-9:
        return 0, n, 0, 0
    r = (lo - b0) % _TWO_PI
    i0 = max(0, math.floor(r / step) - 1)
    i1 = min(n, math.floor((r + width) / step) + 2)
    j0 = max(0, math.floor((r - _TWO_PI) / step) - 1)
    j1 = min(n, math.floor((r + width - _TWO_PI) / step) + 2)
    if i1 < i0:
        i1 = i0
    if j1 < j0:
        j1 = j0
    if j0 < i1 and j1 > i0:     # overlapping (a wide interval): one range
        return min(i0, j0), max(i1, j1), 0, 0
    return i0, i1, j0, j1


@njit(cache=True)
def _fan(phi_lo: float, phi_hi: float, b_lo: float, b_hi: float) -> tuple[float, float, float]:
    """The fan of beam directions: its centre direction and how far points may stand
    behind it (``q . f + |q| k < 0`` for none of its directions); ``k`` < 0: no fan."""
    half = 0.5 * (phi_hi + b_hi - phi_lo - b_lo)
    if half >= math.pi:
        return 1.0, 0.0, -1.0
    mid = 0.5 * (phi_lo + b_lo + phi_hi + b_hi)
    k = math.sin(half - 0.5 * math.pi) if half > 0.5 * math.pi else 0.0
    return math.cos(mid), math.sin(mid), k


@njit(cache=True)
def _cast_faces(xs: np.ndarray, ys: np.ndarray, cs: np.ndarray, sn: np.ndarray,
                b0: float, step: float, b_hi: float, phi_lo: float, phi_hi: float,
                ox: float, oy: float, spread: float, faces: np.ndarray, max_range: float,
                near: np.ndarray) -> None:
    """``near[i]``: the range to the nearest face beam ``i`` hits (left as is if none
    is nearer). Beams from ``(xs, ys)`` along ``(cs, sn)``; their origins within
    ``spread`` of ``(ox, oy)``, their headings (direction less bearing) between
    ``phi_lo`` and ``phi_hi``, their bearings from ``b0`` to ``b_hi`` (evenly spaced
    by ``step``, or 0: any)."""
    n = xs.shape[0]
    fx, fy, fk = _fan(phi_lo, phi_hi, b0, b_hi)
    behind = -2.0 * spread - _EPS
    turn = phi_hi - phi_lo
    for j in range(faces.shape[0]):
        px, py, ex, ey, length = faces[j, 0], faces[j, 1], faces[j, 2], faces[j, 3], faces[j, 4]
        qx, qy = px - ox, py - oy
        dist = (ex * qy - ey * qx) / length     # > 0: the central origin on its free side
        if dist <= -spread or (spread == 0.0 and dist <= 0.0):
            continue                             # every origin on its solid side
        if dist > max_range + spread + _EPS:
            continue                             # beyond the range from every origin
        if fk >= 0.0:                            # wholly behind the fan (a convex region)
            ux, uy = qx + ex, qy + ey
            if (qx * fx + qy * fy + math.sqrt(qx * qx + qy * qy) * fk < behind
                    and ux * fx + uy * fy + math.sqrt(ux * ux + uy * uy) * fk < behind):
                continue
        if dist <= spread + _EPS:
            lo, width = 0.0, _TWO_PI
        else:
            a_end = math.atan2(qy + ey, qx + ex)
            span = (math.atan2(qy, qx) - a_end) % _TWO_PI
            pad = math.asin(spread / dist) + _EPS
            lo, width = a_end - pad - phi_hi, span + 2.0 * pad + turn
        i0, i1, j0, j1 = _beams(lo, width, b0, step, n)
        for k in range(2):
            start, stop = (i0, i1) if k == 0 else (j0, j1)
            for i in range(start, stop):
                c, s = cs[i], sn[i]
                g = ex * s - ey * c
                if g <= 0.0:
                    continue
                dx, dy = px - xs[i], py - ys[i]
                h = c * dy - s * dx
                if h < 0.0 or h > g:
                    continue
                sd = ex * dy - ey * dx
                if sd <= 0.0:
                    continue
                t = sd / g
                if t < near[i]:
                    near[i] = t


@njit(cache=True)
def _cast_circles(xs: np.ndarray, ys: np.ndarray, cs: np.ndarray, sn: np.ndarray,
                  b0: float, step: float, b_hi: float, phi_lo: float, phi_hi: float,
                  ox: float, oy: float, spread: float, circles: np.ndarray,
                  max_range: float, near: np.ndarray) -> None:
    """``near[i]``: the range at which beam ``i`` enters the nearest circle ``(x, y, r)``
    (left as is if none is nearer); as :func:`_cast_faces`."""
    n = xs.shape[0]
    fx, fy, fk = _fan(phi_lo, phi_hi, b0, b_hi)
    turn = phi_hi - phi_lo
    for j in range(circles.shape[0]):
        cx, cy, r = circles[j, 0], circles[j, 1], circles[j, 2]
        qx, qy = cx - ox, cy - oy
        d = math.sqrt(qx * qx + qy * qy)
        if d - r > max_range + spread + _EPS:
            continue
        if fk >= 0.0 and qx * fx + qy * fy + d * fk + r * (1.0 + fk) < -2.0 * spread - _EPS:
            continue
        if d <= r + spread + _EPS:
            lo, width = 0.0, _TWO_PI
        else:
            # its angular radius from the farthest-off origin, plus how far off the
            # direction to its centre can be
            half = math.asin(r / (d - spread)) + math.asin(spread / d) + _EPS
            lo, width = math.atan2(qy, qx) - half - phi_hi, 2.0 * half + turn
        r2 = r * r
        i0, i1, j0, j1 = _beams(lo, width, b0, step, n)
        for k in range(2):
            start, stop = (i0, i1) if k == 0 else (j0, j1)
            for i in range(start, stop):
                c, s = cs[i], sn[i]
                dx, dy = cx - xs[i], cy - ys[i]
                e = c * dy - s * dx
                if e * e > r2:
                    continue
                t = c * dx + s * dy - math.sqrt(r2 - e * e)
                if 0.0 < t < near[i]:
                    near[i] = t


@njit(cache=True)
def _finish(near: np.ndarray, post: np.ndarray,
            max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Ranges (NaN beyond ``max_range``) and reflector flags from the two nearest."""
    n = near.shape[0]
    t = np.empty(n)
    flag = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        a, p = near[i], post[i]
        if p < a:
            a = p
            flag[i] = True
        if a > max_range:
            t[i] = np.nan
            flag[i] = False
        else:
            t[i] = a
    return t, flag


@njit(cache=True)
def _scan(xs: np.ndarray, ys: np.ndarray, phis: np.ndarray, spread: float, cb: np.ndarray,
          sb: np.ndarray, b_lo: float, step: float, b_hi: float, faces: np.ndarray,
          posts: np.ndarray, people: np.ndarray,
          max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """A whole scan from per-beam origins and headings (``spread`` < 0: work it out)."""
    n = xs.shape[0]
    i = n // 2
    ox, oy = xs[i], ys[i]
    if spread < 0.0:
        spread = 0.0
        for k in range(n):
            d = math.hypot(xs[k] - ox, ys[k] - oy)
            if d > spread:
                spread = d
    phi_lo, phi_hi = phis.min(), phis.max()
    cs, sn = np.empty(n), np.empty(n)
    _directions(phis, cb, sb, cs, sn)
    near = np.full(n, np.inf)
    post = np.full(n, np.inf)
    _cast_faces(xs, ys, cs, sn, b_lo, step, b_hi, phi_lo, phi_hi, ox, oy, spread, faces,
                max_range, near)
    _cast_circles(xs, ys, cs, sn, b_lo, step, b_hi, phi_lo, phi_hi, ox, oy, spread, posts,
                  max_range, post)
    _cast_circles(xs, ys, cs, sn, b_lo, step, b_hi, phi_lo, phi_hi, ox, oy, spread, people,
                  max_range, near)
    return _finish(near, post, max_range)


@njit(cache=True)
def _sweep(knots: np.ndarray, weights: np.ndarray, cb: np.ndarray, sb: np.ndarray,
           b_lo: float, step: float, b_hi: float, faces: np.ndarray, posts: np.ndarray,
           people: np.ndarray, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """A whole scan of a sweep given by knots and interpolation weights."""
    n = weights.shape[1]
    xs, ys, phis = np.empty(n), np.empty(n), np.empty(n)
    _interpolate(knots, weights, xs, ys, phis)
    # the beams' origins lie on the polyline through the knots: farthest from the
    # middle beam's at a knot or at the polyline's ends
    i = n // 2
    spread = 0.0
    for k in range(knots.shape[1]):
        d = math.hypot(knots[0, k] - xs[i], knots[1, k] - ys[i])
        if d > spread:
            spread = d
    return _scan(xs, ys, phis, spread, cb, sb, b_lo, step, b_hi, faces, posts, people,
                 max_range)


@njit(cache=True)
def _static_scene(x: float, y: float, phi: float, cb: np.ndarray, sb: np.ndarray,
                  b_lo: float, step: float, b_hi: float, faces: np.ndarray,
                  posts: np.ndarray, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Ranges to the nearest face and to the nearest post per beam (inf: none), every
    beam from ``(x, y)`` heading ``phi``."""
    n = cb.shape[0]
    xs, ys = np.full(n, x), np.full(n, y)
    cs, sn = np.empty(n), np.empty(n)
    _directions(np.full(n, phi), cb, sb, cs, sn)
    near = np.full(n, np.inf)
    post = np.full(n, np.inf)
    _cast_faces(xs, ys, cs, sn, b_lo, step, b_hi, phi, phi, x, y, 0.0, faces, max_range, near)
    _cast_circles(xs, ys, cs, sn, b_lo, step, b_hi, phi, phi, x, y, 0.0, posts, max_range,
                  post)
    return near, post


@njit(cache=True)
def _static_people(near: np.ndarray, post: np.ndarray, x: float, y: float, phi: float,
                   cb: np.ndarray, sb: np.ndarray, b_lo: float, step: float, b_hi: float,
                   people: np.ndarray, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """People on top of a remembered static scene from one origin."""
    n = cb.shape[0]
    if people.shape[0]:
        xs, ys = np.full(n, x), np.full(n, y)
        cs, sn = np.empty(n), np.empty(n)
        _directions(np.full(n, phi), cb, sb, cs, sn)
        near = near.copy()
        _cast_circles(xs, ys, cs, sn, b_lo, step, b_hi, phi, phi, x, y, 0.0, people,
                      max_range, near)
    return _finish(near, post, max_range)


# -- the scene ----------------------------------------------------------------------------

_warm = False


class LaserScene:
    """The lab map as the laser scanners see it; :meth:`cast` gives one scan's ranges.

    ``dynamic`` (optional) gives the people in the lab at clock time ``t`` as
    ``(x, y, radius)`` circles; the emulator asks :meth:`dynamic` for every
    scan and passes the answer to :meth:`cast`.
    """

    def __init__(self, lab_map: LabMap, *, reflector_diameter: float = 0.05,
                 dynamic: Callable[[float], Iterable[Circle]] | None = None) -> None:
        self.lab_map = lab_map
        self.reflector_radius = reflector_diameter / 2.0
        seg = _segments(lab_map)
        #: the faces as rows (px, py, ex, ey, length)
        self._faces = np.ascontiguousarray(
            np.column_stack([seg, np.hypot(seg[:, 2], seg[:, 3])]).reshape(-1, 5))
        #: the reflector posts as rows (x, y, radius)
        self._posts = np.array([(r.x, r.y, self.reflector_radius) for r in lab_map.reflectors],
                               dtype=float).reshape(-1, 3)
        self._dynamic = dynamic
        #: static scenes from one origin: ranges to the nearest face and post per beam
        self._static_cache: OrderedDict[tuple[object, ...],
                                        tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._bearing_cache: dict[bytes, _Bearings] = {}
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from the cache) every casting path now, before the clock
        runs: a scanner first sweeps while it moves on the platform's first move, and
        compiling then stopped the real-time loop for two seconds (the drives faulted)."""
        global _warm
        if _warm:
            return
        bearings = np.linspace(-math.pi / 2, math.pi / 2, 5)
        person = [(0.5, 0.0, 0.2)]
        for circles in ((), person):
            self.cast(0.0, 0.0, 0.0, bearings, circles)
            self.cast(np.zeros(5), np.zeros(5), np.zeros(5), bearings, circles)
            knots = np.array([[0.0, 0.01, 0.02], [0.0, 0.0, 0.0], [0.0, 0.001, 0.002]])
            weights = np.zeros((3, 5))
            weights[0] = 1.0
            self.cast_sweep(knots, weights, bearings, circles)
        self._static_cache.clear()
        _warm = True

    @property
    def n_segments(self) -> int:
        return self._faces.shape[0]

    def set_dynamic(self, fn: Callable[[float], Iterable[Circle]] | None) -> None:
        """Give (or take away) the source of dynamic obstacles."""
        self._dynamic = fn

    def dynamic(self, t: float) -> list[Circle]:
        """The dynamic obstacles at clock time ``t`` (none unless a source was given)."""
        if self._dynamic is None:
            return []
        return [(float(x), float(y), float(r)) for x, y, r in self._dynamic(t)]

    # -- casting -----------------------------------------------------------------------
    def cast(self, x: float | np.ndarray, y: float | np.ndarray, phi: float | np.ndarray,
             bearings: np.ndarray, circles: Sequence[Circle] = (), *,
             max_range: float = MAX_RANGE) -> tuple[np.ndarray, np.ndarray]:
        """Ranges (m, NaN: no echo within ``max_range``) and reflector flags of a scan.

        The scanner is at ``(x, y)`` heading ``phi`` (lab frame); beam ``i``
        points at ``phi + bearings[i]``. ``x``, ``y``, ``phi`` are scalars or
        per-beam arrays. ``circles`` are dynamic obstacles ``(x, y, radius)``.
        """
        bb = self._bearings(bearings)
        n = bb.cos.shape[0]
        if n == 0:
            return np.zeros(0), np.zeros(0, dtype=bool)
        max_range = float(max_range)
        people = _people(circles)
        if not (isinstance(x, np.ndarray) or isinstance(y, np.ndarray)
                or (isinstance(phi, np.ndarray) and phi.ndim > 0)):
            x, y, phi = float(x), float(y), float(phi)
            key = (x, y, phi, max_range, bb.key)
            st = self._static_cache.get(key)
            if st is None:
                st = _static_scene(x, y, phi, bb.cos, bb.sin, bb.lo, bb.step, bb.hi,
                                   self._faces, self._posts, max_range)
                self._static_cache[key] = st   # never handed out: results are copies
                if len(self._static_cache) > _STATIC_CACHE:
                    self._static_cache.popitem(last=False)
            else:
                self._static_cache.move_to_end(key)
            return _static_people(st[0], st[1], x, y, phi, bb.cos, bb.sin, bb.lo, bb.step,
                                  bb.hi, people, max_range)
        xs = np.empty(n)
        xs[:] = x
        ys = np.empty(n)
        ys[:] = y
        phis = np.empty(n)
        phis[:] = phi
        if phis.max() - phis.min() > math.pi:
            phis = np.unwrap(phis)  # per-beam headings given wrapped
        return _scan(xs, ys, phis, -1.0, bb.cos, bb.sin, bb.lo, bb.step, bb.hi, self._faces,
                     self._posts, people, max_range)

    def cast_sweep(self, knots: np.ndarray, weights: np.ndarray, bearings: np.ndarray,
                   circles: Sequence[Circle] = (), *,
                   max_range: float = MAX_RANGE) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`cast` for a scanner that moves while it sweeps its beams (the emulator's).

        ``knots`` (3 x k) are the scanner's poses as columns ``(x, y, phi)`` at
        a few instants of the sweep (headings continuous); ``weights`` (k x
        beams) interpolate them to each beam, each column a point of the
        polyline through the knots (non-negative, summing to one). The same
        as ``cast(*(knots @ weights), bearings, circles, max_range=max_range)``.
        """
        bb = self._bearings(bearings)
        return _sweep(np.ascontiguousarray(knots, dtype=float),
                      np.ascontiguousarray(weights, dtype=float), bb.cos, bb.sin, bb.lo,
                      bb.step, bb.hi, self._faces, self._posts, _people(circles),
                      float(max_range))

    def _bearings(self, bearings: np.ndarray) -> _Bearings:
        """The bearings' cosines and sines, spacing and bounds (remembered)."""
        b = np.ascontiguousarray(bearings, dtype=float)
        key = b.tobytes()
        bb = self._bearing_cache.get(key)
        if bb is None:
            n = b.shape[0]
            step = float(_even_step(b)) if n else 0.0
            lo, hi = (float(b.min()), float(b.max())) if n else (0.0, 0.0)
            bb = _Bearings(key, np.cos(b), np.sin(b), step, lo, hi)
            if len(self._bearing_cache) >= _STATIC_CACHE:
                self._bearing_cache.clear()
            self._bearing_cache[key] = bb
        return bb


_NOBODY = np.zeros((0, 3))


def _people(circles: Sequence[Circle]) -> np.ndarray:
    """Dynamic obstacles as rows ``(x, y, r)``."""
    if not len(circles):
        return _NOBODY
    return np.ascontiguousarray(np.asarray(circles, dtype=float).reshape(-1, 3))
