"""Camera.grab: the frame as a future, taken off the clock's thread in real time."""

from __future__ import annotations

import gc
import threading

import cv2
import numpy as np
import pytest

from labbot_core.hw.camera import CameraError, OpenCVCamera
from labbot_core.sim.camera import SimCamera, SimCameraParams
from labbot_core.timing import Scheduler
from labbot_core.timing.heap import freeze_heap, thaw_heap

PARAMS = SimCameraParams.from_config()


def test_accelerated_grab_is_the_same_frame_as_capture_at_once():
    a = SimCamera(Scheduler(), "cedex", PARAMS, np.random.default_rng(5))
    b = SimCamera(Scheduler(), "cedex", PARAMS, np.random.default_rng(5))
    fut = a.grab(displacement=(1.5, -2.0, 3.0))
    assert fut.done()
    assert np.array_equal(fut.result(), b.capture((1.5, -2.0, 3.0)))
    assert a.scene == b.scene          # the displacement was for that picture only
    assert a.counters["frames"] == 1


def test_real_time_grab_renders_while_the_loop_runs_on():
    sched = Scheduler(realtime=True)
    cam = SimCamera(sched, "cedex", PARAMS, np.random.default_rng(5))
    ref = SimCamera(Scheduler(), "cedex", PARAMS, np.random.default_rng(5))
    ticks: list[float] = []
    timer = sched.call_every(0.002, lambda: ticks.append(sched.now()))
    delivered_on: list[str] = []
    cam.add_listener(lambda _f: delivered_on.append(threading.current_thread().name))
    try:
        start = sched.now()
        fut = cam.grab(displacement=(1.5, -2.0, 3.0))
        cam.set_scene(device=None)     # the scene changes at once; the picture was taken
        frame = sched.run_until_complete(fut, timeout=10.0)
        took = sched.now() - start
    finally:
        timer.cancel()
        cam.close()
    assert np.array_equal(frame, ref.capture((1.5, -2.0, 3.0)))
    assert delivered_on == [threading.current_thread().name]   # on the clock's thread
    during = [t for t in ticks if start < t < start + took]
    # the 2 ms timer kept running while the frame rendered (not one late burst after)
    print(f"{len(during)} ticks in {took * 1e3:.0f} ms")
    assert len(during) >= 0.25 * took / 0.002, (len(during), took)


def test_a_bad_frame_from_a_grab_is_a_camera_error(tmp_path):
    path = tmp_path / "f_000.png"
    assert cv2.imwrite(str(path), np.zeros((480, 640, 3), np.uint8))
    sched = Scheduler(realtime=True)
    cam = OpenCVCamera("wrist", sched, str(tmp_path / "f_%03d.png"))
    try:
        with pytest.raises(CameraError, match=r"frame of shape \(480, 640, 3\)"):
            sched.run_until_complete(cam.grab(), timeout=10.0)
        with pytest.raises(CameraError, match="no frame from"):
            sched.run_until_complete(cam.grab(), timeout=10.0)
    finally:
        cam.close()
    assert cam.counters["bad_frames"] == 1 and cam.counters["read_errors"] == 1


def test_the_heap_stays_frozen_while_any_holder_remains():
    if gc.get_freeze_count():
        pytest.skip("a real-time robot of another test holds the heap frozen")
    try:
        assert freeze_heap() > 0
        first = gc.get_freeze_count()
        freeze_heap()
        thaw_heap()
        assert gc.get_freeze_count() >= first      # one holder left: still frozen
    finally:
        thaw_heap()
    assert gc.get_freeze_count() == 0
    thaw_heap()                                     # one too many: nothing happens
    assert gc.get_freeze_count() == 0
