"""The compiled reflector detection against the plain-Python version it replaced.

Thousands of scans: posts cast from the reference lab with the LMS-200's
noise (both resolutions), thin-ray posts at random ranges and bearings, and
hand-made edge cases (clusters at the first and last beam, flagged beams
without echo, range jumps that split a cluster, the bounds disagreeing).
Every detection must agree with the reference to rounding.
"""

import math

import numpy as np
import pytest

from labbot_core.geometry import Pose2D
from labbot_core.hw.laser import Scan
from labbot_core.hw.lms200.timing import scan_bearings
from labbot_core.localization.detect import detect_array, detect_reflectors
from labbot_core.motion.controller import footprint_clear
from labbot_core.sim.raycast import LaserScene
from tests.detect_reference import detect_reflectors_python

DIAMETER, RANGE_SIGMA, FLOOR = 0.08, 0.005, 0.00087


def assert_same(scan: Scan, diameter: float = DIAMETER, range_sigma: float = RANGE_SIGMA,
                floor: float = FLOOR) -> int:
    want = detect_reflectors_python(scan, diameter, range_sigma, floor)
    got = detect_reflectors(scan, diameter, range_sigma, floor)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g.beams == w.beams
        for name in ("range", "bearing", "t", "sigma_range", "sigma_bearing"):
            assert getattr(g, name) == pytest.approx(getattr(w, name), rel=1e-12, abs=1e-15), \
                name
    rows = detect_array(scan, diameter, range_sigma, floor)
    assert rows.shape == (len(want), 6)
    return len(want)


@pytest.fixture(scope="module")
def scene(biolab):
    return LaserScene(biolab, reflector_diameter=DIAMETER)


@pytest.mark.parametrize("resolution", [1.0, 0.5])
def test_scans_of_the_lab_with_noise(biolab, scene, resolution):
    rng = np.random.default_rng(int(resolution * 10))
    bearings = scan_bearings(180, resolution)
    minx, miny, maxx, maxy = biolab.room.bounds
    scans = detections = 0
    while scans < 600:
        x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
        if not footprint_clear(biolab, x, y, 0.35):
            continue
        pose = Pose2D(x, y, rng.uniform(-math.pi, math.pi))
        ranges, flags = scene.cast(pose.x, pose.y, pose.phi, bearings)
        noisy = np.round((ranges + rng.normal(0.0, 0.01, len(ranges))) * 1000) / 1000
        scan = Scan("front", rng.uniform(0, 1e4), 1.0 / 75 / 361, bearings, noisy, flags)
        detections += assert_same(scan)
        scans += 1
    assert detections > 2 * scans  # the lab's posts are seen, several per scan


def test_thin_ray_posts_at_random():
    from tests.test_localization_parts import thin_ray_scan
    rng = np.random.default_rng(7)
    total = 0
    for k in range(1500):
        posts = [(d * math.cos(a), d * math.sin(a)) for d, a in
                 zip(rng.uniform(0.3, 8.0, 3), rng.uniform(-1.6, 1.6, 3), strict=True)]
        radius = rng.choice([0.02, 0.025, 0.04, 0.05])
        scan = thin_ray_scan(posts, 0.5 if k % 2 else 1.0, radius=radius)
        scan.ranges[:] += rng.normal(0, 0.005, len(scan.ranges))
        total += assert_same(scan, 2 * radius, rng.uniform(0, 0.01), rng.uniform(0, 1e-3))
    assert total > 2000


def test_edge_cases():
    n = 181
    ang = np.linspace(-math.pi / 2, math.pi / 2, n)

    def scan(ranges: np.ndarray, flags: np.ndarray) -> Scan:
        return Scan("rear", 5.0, 1e-4, ang, ranges, flags)

    r = np.full(n, 3.0)
    f = np.zeros(n, dtype=bool)
    assert assert_same(scan(r, f)) == 0                       # nothing flagged
    f[[0, 1, n - 2, n - 1]] = True                            # at both ends of the field
    assert assert_same(scan(r, f)) == 2
    r2 = r.copy()
    r2[[0, n - 1]] = np.nan                                   # flagged without an echo
    assert assert_same(scan(r2, f)) == 2
    r2[[1, n - 2]] = np.nan
    assert assert_same(scan(r2, f)) == 0
    f3 = np.zeros(n, dtype=bool)
    f3[50:56] = True
    r3 = r.copy()
    r3[53:56] = 3.5                                           # a range jump: two posts
    assert assert_same(scan(r3, f3)) == 2
    r3[52] = np.nan                                           # a gap without echo
    assert assert_same(scan(r3, f3)) == 2
    f4 = np.zeros(n, dtype=bool)
    f4[90:100] = True                                         # too wide for the post:
    assert assert_same(scan(np.full(n, 1.0), f4)) == 1        # the bounds disagree
    assert detect_reflectors(Scan("x", 0.0, 1e-4, ang[:1], r[:1], f[:1]), DIAMETER,
                             RANGE_SIGMA, FLOOR) == []        # one beam is no scan
