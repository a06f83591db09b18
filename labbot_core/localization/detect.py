"""Reflector detections from one laser scan: clusters of flagged beams.

A retro-reflector post (a cylinder of radius ``R`` at range ``d``) covers the
bearings ``alpha +- h`` with ``h = asin(R / d)``. The flagged beams of a
cluster, ``theta_f .. theta_l`` with spacing ``delta``, bound its centre:
the first and last flagged beams lie inside the post and their unflagged
neighbours outside, so

    max(theta_l - h, theta_f - delta + h) <= alpha <= min(theta_f + h, theta_l + delta - h).

The centre is the middle of that interval and its uncertainty the interval's
width over sqrt(12) (never below a floor); the beam grid's quantisation is
thus modelled, not ignored. The range to the centre averages, over the
flagged beams, the measured range plus the depth of the post's surface at
that beam, taken as its mean over the offsets the centre's interval allows
(reading it at the interval's middle would bias far, single-beam posts long
by about a fifth of their radius), weighting the central beams most.

The loops are compiled (numba, cached on disk like the EKF's kernels): the
localizer detects on every scan of both scanners, 150 scans per second.
:func:`detect_array` gives the detections as one array (what the localizer
uses), :func:`detect_reflectors` as :class:`Detection` objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from labbot_core.hw.laser import Scan

__all__ = ["COLUMNS", "Detection", "detect_array", "detect_reflectors", "detections_of",
           "warm_up"]

#: adjacent flagged beams whose ranges differ more than this belong to two posts
_SPLIT = 0.15

#: the columns of :func:`detect_array`'s rows
COLUMNS = ("range", "bearing", "t", "sigma_range", "sigma_bearing", "beams")


@dataclass(frozen=True, slots=True)
class Detection:
    range: float          # scanner to post centre (m)
    bearing: float        # scanner frame (rad)
    t: float              # clock time of the beam at the centre
    sigma_range: float
    sigma_bearing: float
    beams: int


@njit(cache=True)
def _depth_integral(radius: float, lat: float) -> float:
    """Integral of sqrt(R^2 - l^2) dl from 0 to ``lat``."""
    return 0.5 * (lat * math.sqrt(max(radius * radius - lat * lat, 0.0))
                  + radius * radius * math.asin(max(-1.0, min(1.0, lat / radius))))


@njit(cache=True)
def _depth_stats(radius: float, a: float, b: float) -> tuple[float, float]:
    """Mean and standard deviation of sqrt(R^2 - l^2) for l uniform in [a, b]."""
    if b - a < 1e-9:
        return math.sqrt(max(radius * radius - a * a, 0.0)), 0.0
    mean = (_depth_integral(radius, b) - _depth_integral(radius, a)) / (b - a)
    second = radius * radius - (a * a + a * b + b * b) / 3.0
    return mean, math.sqrt(max(second - mean * mean, 0.0))


@njit(cache=True)
def _detect(ranges: np.ndarray, flags: np.ndarray, a0: float, delta: float, t0: float,
            dt: float, radius: float, range_sigma: float, bearing_floor: float,
            split: float) -> np.ndarray:
    """One row per cluster of flagged beams with finite ranges (see :data:`COLUMNS`)."""
    n = ranges.shape[0]
    out = np.empty((0, 6))
    if n < 2:
        return out
    # the flagged beams with an echo, then their clusters: runs of consecutive beams,
    # split where the range jumps (two posts)
    idx = np.empty(n, dtype=np.int64)
    k_flag = 0
    for i in range(n):
        if flags[i] and math.isfinite(ranges[i]):
            idx[k_flag] = i
            k_flag += 1
    if k_flag == 0:
        return out
    starts = np.empty(k_flag, dtype=np.int64)
    ends = np.empty(k_flag, dtype=np.int64)
    n_cl = 0
    start = prev = idx[0]
    for k in range(1, k_flag):
        i = idx[k]
        if i != prev + 1 or abs(ranges[i] - ranges[prev]) > split:
            starts[n_cl] = start
            ends[n_cl] = prev
            n_cl += 1
            start = i
        prev = i
    starts[n_cl] = start
    ends[n_cl] = prev
    n_cl += 1
    out = np.empty((n_cl, 6))
    sqrt12 = math.sqrt(12.0)
    for c in range(n_cl):
        f = starts[c]
        last = ends[c]
        r_min = ranges[f]
        for i in range(f + 1, last + 1):
            if ranges[i] < r_min:
                r_min = ranges[i]
        d0 = r_min + radius
        h = math.asin(min(1.0, radius / d0))
        tf = a0 + f * delta
        tl = a0 + last * delta
        lo = tl - h
        hi = tf + h
        if f > 0:
            lo = max(lo, tf - delta + h)
        if last < n - 1:
            hi = min(hi, tl + delta - h)
        if lo <= hi:
            alpha = 0.5 * (lo + hi)
            sigma_b = math.hypot((hi - lo) / sqrt12, bearing_floor)
            lo_c, hi_c = lo, hi
        else:  # the bounds disagree (noise at the edges): the middle of the cluster
            alpha = 0.5 * (tf + tl)
            sigma_b = math.hypot(delta / sqrt12, bearing_floor)
            lo_c, hi_c = alpha, alpha
        num = 0.0
        den = 0.0
        spread = 0.0
        for i in range(f, last + 1):
            r = ranges[i]
            a = a0 + i * delta
            lateral = d0 * math.sin(a - alpha)
            q = lateral / radius
            weight = 1.0 - min(q * q, 1.0) + 1e-3  # central beams first
            # the depth of the post's surface where the beam hit it: its mean and
            # spread over the offsets the centre's interval allows (read at the
            # interval's middle it would be biased long)
            l1 = max(-radius, min(radius, d0 * math.sin(a - hi_c)))
            l2 = max(-radius, min(radius, d0 * math.sin(a - lo_c)))
            mean, sd = _depth_stats(radius, min(l1, l2), max(l1, l2))
            num += (r + mean) * weight
            spread += sd * weight
            den += weight
        beams = last - f + 1
        # the beams share one centre, so their depth errors are correlated: no averaging
        out[c, 0] = num / den
        out[c, 1] = alpha
        out[c, 2] = t0 + (alpha - a0) / delta * dt
        out[c, 3] = math.hypot(range_sigma / math.sqrt(beams), spread / den)
        out[c, 4] = sigma_b
        out[c, 5] = beams
    return out


def detect_array(scan: Scan, diameter: float, range_sigma: float,
                 bearing_floor: float) -> np.ndarray:
    """Every reflector post the scan's flagged beams show: one row each (:data:`COLUMNS`).

    ``range_sigma`` is one beam's range noise (averaged over a post's beams),
    ``bearing_floor`` is added to the bearing interval's uncertainty. Beam
    ``i``'s bearing is taken as ``angles[0] + i (angles[1] - angles[0])``.
    """
    ranges = scan.ranges
    if len(ranges) < 2:
        return np.empty((0, 6))
    a0 = float(scan.angles[0])
    return _detect(np.ascontiguousarray(ranges, dtype=np.float64),
                   np.ascontiguousarray(scan.reflector, dtype=np.bool_), a0,
                   float(scan.angles[1]) - a0, float(scan.t), float(scan.dt), 0.5 * diameter,
                   float(range_sigma), float(bearing_floor), _SPLIT)


def detections_of(rows: np.ndarray) -> list[Detection]:
    """The rows of :func:`detect_array` as :class:`Detection` objects."""
    return [Detection(float(r[0]), float(r[1]), float(r[2]), float(r[3]), float(r[4]),
                      int(r[5])) for r in rows]


def detect_reflectors(scan: Scan, diameter: float, range_sigma: float,
                      bearing_floor: float) -> list[Detection]:
    """Every reflector post the scan's flagged beams show, with its uncertainty.

    ``range_sigma`` is one beam's range noise (averaged over a post's beams),
    ``bearing_floor`` is added to the bearing interval's uncertainty.
    """
    return detections_of(detect_array(scan, diameter, range_sigma, bearing_floor))


_warm = False


def warm_up() -> None:
    """Compile (or load from the cache) the kernel now, not on the first live scan."""
    global _warm
    if _warm:
        return
    ranges = np.array([2.0, 2.0, 2.01, 3.0])
    _detect(ranges, np.array([False, True, True, False]), -0.1, 0.01, 0.0, 1e-4, 0.04,
            0.005, 0.001, _SPLIT)
    _warm = True
