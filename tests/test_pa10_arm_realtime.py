"""The simulated PA-10 in real time: a cartesian path is worked out off the clock's thread."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from labbot_core.hw.arm import OutOfReach, Transform
from labbot_core.sim.pa10_arm import SimPa10Arm
from labbot_core.timing import Scheduler

DOWN = math.pi
A = Transform.from_coords(0.50, 0.00, 0.30, DOWN)
FAR = Transform.from_coords(0.30, -0.30, 0.40, DOWN, 0.0, math.radians(40))


def arm_on(sched: Scheduler) -> SimPa10Arm:
    arm = SimPa10Arm("arm", sched)
    sched.run_until_complete(arm.start(), timeout=10)
    sched.run_until_complete(arm.movej(A), timeout=60)
    return arm


def test_a_long_line_ends_where_the_accelerated_one_does_and_the_loop_runs_on():
    sched = Scheduler(realtime=True, speed=20.0)
    arm = arm_on(sched)
    ref_sched = Scheduler()
    ref = arm_on(ref_sched)
    end_ref = ref_sched.run_until_complete(ref.move(FAR, 0.3), timeout=3600)
    beats: list[float] = []
    timer = sched.call_every(0.002 * sched.speed, lambda: beats.append(time.perf_counter()))
    first_tick: list[float] = []
    arm.add_listener(lambda _s: first_tick or first_tick.append(time.perf_counter()))
    try:
        sched.run_for(0.1 * sched.speed)
        t = time.perf_counter()
        fut = arm.move(FAR, 0.3)        # slow: about 110 ms of inverse kinematics
        returned = time.perf_counter() - t
        assert arm.moving and not fut.done()     # busy while the path is worked out
        end = sched.run_until_complete(fut, timeout=600)
    finally:
        timer.cancel()
        arm.close()
    assert returned < 0.01                         # the call itself returns at once
    assert end.reason == end_ref.reason
    np.testing.assert_allclose(arm.joints(), ref.joints(), atol=1e-12)
    assert len(arm.trace) == len(ref.trace)
    # while the path was worked out (call to first servo cycle) the loop's 2 ms timer
    # went on: its longest gap is well under the planning's time (inline, it would
    # have been all of it)
    planning = first_tick[0] - t
    during = [b for b in beats if t <= b <= first_tick[0]]
    gaps = np.diff([t, *during, first_tick[0]])
    assert planning > 0.02, planning
    assert gaps.max() < 0.5 * planning, (gaps.max(), planning)


def test_a_halt_while_the_path_is_worked_out_ends_the_move_halted_and_nothing_moves():
    sched = Scheduler(realtime=True, speed=20.0)
    arm = arm_on(sched)
    before = arm.joints().copy()
    n = len(arm.trace)
    try:
        fut = arm.move(FAR)
        arm.halt()
        end = sched.run_until_complete(fut, timeout=10)
        sched.run_for(6.0)                        # the plan arrives meanwhile, unused
    finally:
        arm.close()
    assert end.reason == "halted"
    assert not arm.moving
    np.testing.assert_array_equal(arm.joints(), before)
    assert len(arm.trace) == n


def test_a_path_out_of_the_workspace_fails_the_future_and_the_arm_stays():
    sched = Scheduler(realtime=True, speed=20.0)
    arm = SimPa10Arm("arm", sched)
    try:
        sched.run_until_complete(arm.start(), timeout=10)
        left = Transform.from_coords(0.30, 0.30, 0.10, DOWN)
        right = Transform.from_coords(0.30, -0.30, 0.10, DOWN)
        sched.run_until_complete(arm.movej(left), timeout=60)
        before = arm.joints().copy()
        fut = arm.move(right)
        with pytest.raises(OutOfReach, match="the path leaves the workspace"):
            sched.run_until_complete(fut, timeout=10)
    finally:
        arm.close()
    assert not arm.moving
    np.testing.assert_array_equal(arm.joints(), before)
