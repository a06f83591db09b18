"""The compiled protective-field check against the numpy version it replaced.

Scans of the reference lab with people standing about, from random poses,
against every field shape (forward, reversing, turning in place): the count
of unexplained points in the field and the nearest of them must be what the
numpy computation gives.
"""

import math

import numpy as np
import pytest

from labbot_core.geometry import Pose2D
from labbot_core.hw.lms200.timing import scan_bearings
from labbot_core.motion.controller import _field_points, footprint_clear
from labbot_core.motion.field import FieldShape, MapDistance, ProtectiveField
from labbot_core.sim.raycast import LaserScene

EXPLAINED = 0.08


def numpy_field(ranges, angles, mount: Pose2D, shape: FieldShape, pose: Pose2D,
                distance: MapDistance):
    """The controller's former field check: None (no echo), or (occupied, where)."""
    ok = np.isfinite(ranges)
    if not ok.any():
        return None
    r, a = ranges[ok], angles[ok]
    sx, sy = r * np.cos(a), r * np.sin(a)
    c, s = math.cos(mount.phi), math.sin(mount.phi)
    px = mount.x + c * sx - s * sy
    py = mount.y + s * sx + c * sy
    inside = shape.contains(px, py)
    if not inside.any():
        return False, None
    cp, sp = math.cos(pose.phi), math.sin(pose.phi)
    wx = pose.x + cp * px[inside] - sp * py[inside]
    wy = pose.y + sp * px[inside] + cp * py[inside]
    unexplained = distance(wx, wy) > EXPLAINED
    if int(unexplained.sum()) < 2:
        return False, None
    k = int(np.argmin(np.hypot(px[inside][unexplained], py[inside][unexplained])))
    return True, (float(wx[unexplained][k]), float(wy[unexplained][k]))


@pytest.mark.parametrize("resolution", [1.0, 0.5])
def test_field_check_is_the_numpy_check(biolab, resolution):
    rng = np.random.default_rng(int(4 * resolution))
    scene = LaserScene(biolab, reflector_diameter=0.08)
    distance = MapDistance(biolab, post_diameter=0.08)
    field = ProtectiveField(biolab.robot_radius, 0.1, 0.1, 0.1, 0.8, 0.05)
    explained = float(distance.grid.dtype.type(EXPLAINED))
    bearings = scan_bearings(180, resolution)
    cos_a, sin_a = np.cos(bearings), np.sin(bearings)
    minx, miny, maxx, maxy = biolab.room.bounds
    outcomes = {None: 0, False: 0, True: 0}
    done = 0
    while done < 800:
        x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
        if not footprint_clear(biolab, x, y, biolab.robot_radius):
            continue
        truth = Pose2D(x, y, rng.uniform(-math.pi, math.pi))
        mount = Pose2D(0.3, 0.0, 0.0) if done % 2 else Pose2D(-0.3, 0.02, math.pi)
        sensor = truth.compose(mount)
        people = [(x + rng.uniform(-1.5, 1.5), y + rng.uniform(-1.5, 1.5), 0.2)
                  for _ in range(rng.integers(0, 3))]
        ranges, _ = scene.cast(sensor.x, sensor.y, sensor.phi, bearings, people)
        ranges = ranges + rng.normal(0, 0.01, len(ranges))
        if done % 50 == 0:
            ranges[:] = np.nan                  # no echo at all
        # the estimate a few centimetres off the truth, as the filter's can be
        est = Pose2D(x + rng.normal(0, 0.03), y + rng.normal(0, 0.03),
                     truth.phi + rng.normal(0, 0.01))
        speed = rng.choice([0.0, 0.2, 0.5, -0.3])
        shape = field.shape(speed, turning=bool(rng.integers(0, 2)))
        want = numpy_field(ranges, bearings, mount, shape, est, distance)
        count, wx, wy = _field_points(ranges, cos_a, sin_a, mount.x, mount.y,
                                      math.cos(mount.phi), math.sin(mount.phi), shape.radius,
                                      shape.ahead, shape.half_width, shape.direction, est.x,
                                      est.y, math.cos(est.phi), math.sin(est.phi),
                                      distance.grid, distance.x0, distance.y0, distance.res,
                                      explained)
        if want is None:
            assert count == -1
        else:
            assert (count >= 2) == want[0]
            if want[0]:
                assert (wx, wy) == want[1]
        outcomes[None if want is None else want[0]] += 1
        done += 1
    assert min(outcomes.values()) >= 15, outcomes   # every outcome seen often
