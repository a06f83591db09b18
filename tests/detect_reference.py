"""The reflector detection as it was written in plain Python, before it was compiled.

An independent reference for :mod:`labbot_core.localization.detect`: the
tests run both on many scans and compare every detection.
"""

from __future__ import annotations

import math

import numpy as np

from labbot_core.hw.laser import Scan
from labbot_core.localization.detect import Detection

#: adjacent flagged beams whose ranges differ more than this belong to two posts
_SPLIT = 0.15


def _depth_integral(radius: float, lat: float) -> float:
    """Integral of sqrt(R^2 - l^2) dl from 0 to ``lat``."""
    return 0.5 * (lat * math.sqrt(max(radius * radius - lat * lat, 0.0))
                  + radius * radius * math.asin(max(-1.0, min(1.0, lat / radius))))


def _depth_stats(radius: float, a: float, b: float) -> tuple[float, float]:
    """Mean and standard deviation of sqrt(R^2 - l^2) for l uniform in [a, b]."""
    if b - a < 1e-9:
        return math.sqrt(max(radius * radius - a * a, 0.0)), 0.0
    mean = (_depth_integral(radius, b) - _depth_integral(radius, a)) / (b - a)
    second = radius * radius - (a * a + a * b + b * b) / 3.0
    return mean, math.sqrt(max(second - mean * mean, 0.0))


def _clusters(idx: list[int], ranges: list[float]) -> list[tuple[int, int]]:
    """Runs of consecutive flagged beams (split where the range jumps: two posts)."""
    out = []
    start = prev = idx[0]
    for k, i in enumerate(idx[1:], start=1):
        if i != prev + 1 or abs(ranges[k] - ranges[k - 1]) > _SPLIT:
            out.append((start, prev))
            start = i
        prev = i
    out.append((start, prev))
    return out


def detect_reflectors_python(scan: Scan, diameter: float, range_sigma: float,
                      bearing_floor: float) -> list[Detection]:
    """Every reflector post the scan's flagged beams show, with its uncertainty.

    ``range_sigma`` is one beam's range noise (averaged over a post's beams),
    ``bearing_floor`` is added to the bearing interval's uncertainty.
    """
    flags = scan.reflector
    ranges_arr = scan.ranges
    idx_arr = np.flatnonzero(flags)
    if len(idx_arr) == 0 or len(ranges_arr) < 2:
        return []
    r_flag = ranges_arr[idx_arr].tolist()
    keep = [k for k, r in enumerate(r_flag) if math.isfinite(r)]
    if not keep:
        return []
    idx = [int(idx_arr[k]) for k in keep]
    r_flag = [r_flag[k] for k in keep]
    angles = scan.angles
    n = len(ranges_arr)
    a0 = float(angles[0])
    delta = float(angles[1]) - a0
    radius = 0.5 * diameter
    out = []
    pos = {i: k for k, i in enumerate(idx)}
    for f, last in _clusters(idx, r_flag):
        beam_r = r_flag[pos[f]:pos[last] + 1]
        beam_ang = [a0 + i * delta for i in range(f, last + 1)]
        d0 = min(beam_r) + radius
        h = math.asin(min(1.0, radius / d0))
        tf, tl = beam_ang[0], beam_ang[-1]
        lo = tl - h
        hi = tf + h
        if f > 0:
            lo = max(lo, tf - delta + h)
        if last < n - 1:
            hi = min(hi, tl + delta - h)
        if lo <= hi:
            alpha = 0.5 * (lo + hi)
            sigma_b = math.hypot((hi - lo) / math.sqrt(12.0), bearing_floor)
        else:  # the bounds disagree (noise at the edges): the middle of the cluster
            alpha = 0.5 * (tf + tl)
            sigma_b = math.hypot(delta / math.sqrt(12.0), bearing_floor)
        num = den = spread = 0.0
        lo_c, hi_c = (lo, hi) if lo <= hi else (alpha, alpha)
        for r, a in zip(beam_r, beam_ang, strict=True):
            lateral = d0 * math.sin(a - alpha)
            weight = 1.0 - min((lateral / radius) ** 2, 1.0) + 1e-3  # central beams first
            # the depth of the post's surface where the beam hit it: its mean and
            # spread over the offsets the centre's interval allows (read at the
            # interval's middle it would be biased long)
            l1 = max(-radius, min(radius, d0 * math.sin(a - hi_c)))
            l2 = max(-radius, min(radius, d0 * math.sin(a - lo_c)))
            mean, sd = _depth_stats(radius, min(l1, l2), max(l1, l2))
            num += (r + mean) * weight
            spread += sd * weight
            den += weight
        d = num / den
        # the beams share one centre, so their depth errors are correlated: no averaging
        sigma_r = math.hypot(range_sigma / math.sqrt(len(beam_r)), spread / den)
        k = (alpha - a0) / delta
        out.append(Detection(d, alpha, scan.t + k * scan.dt, sigma_r, sigma_b, last - f + 1))
    return out
