"""The operator console's cost and responsiveness, headless, with the pose at 50 Hz.

A robot on the simulated lab runs in this process with its pose published at
50 Hz (the localizer's ``pose_rate``, raised from 20 Hz for the measurement),
its clock paced to the wall clock (accelerated and driven on its own thread
at 1x: the same work and event rates as real time, but a loaded machine
cannot trip the drives' timeouts mid-measurement; ``--realtime`` uses the
real-time clock instead); the console (``ConsoleApp``) runs on it headless at
120 x 40.
Every frame the console produces is also turned into the bytes a terminal
driver would write (``render_segments``), so rendering is paid as on a real
terminal; only the write itself is left out.

Figures:

* **CPU share of the console**, in percent of one core: the process's CPU
  time minus that of the threads the robot had before the console started
  (its scheduler, drivers, emulators), over a window with the robot
  standing still and one with it driving (``PickCedexCedex``'s move to the
  CEDEX). Target: under 20 %.
* **key to screen**, the time from a key event entering the app to the first
  frame that shows its effect: ``m`` (magnify the uncertainty ellipse: the
  map is drawn again) and ``b`` (a breakpoint: a call to the robot on a
  worker thread, its answer, the script view drawn again). Target: p95
  under 50 ms.

The frame hook wraps the app's private ``_display`` (the one place a headless
app hands over a finished frame). The figures are disturbed by whatever else
the machine runs; the last line is a JSON object.

    .venv/bin/python bench/console.py [--idle S] [--moving S] [--trials N]
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import io
import json
import os
import random
import re
import statistics
import sys
import threading
import time
from pathlib import Path

from rich.console import Console
from textual import events

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from labbot_core.api.client import InProcessClient
from labbot_core.api.robot import Robot
from labbot_core.config import load_config
from labconsole.app import ConsoleApp
from labconsole.widgets.map import ELLIPSE_SCALES

_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][0-9A-Za-z]|\x1b[=>78]")
_TICK = os.sysconf("SC_CLK_TCK")


def thread_cpu() -> dict[int, float]:
    """CPU seconds of every live thread of this process, by native id."""
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat", encoding="ascii") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(tid)] = (int(fields[11]) + int(fields[12])) / _TICK
    return out


def process_cpu() -> float:
    t = os.times()
    return t.user + t.system


class FrameHook:
    """Stands in the app's frame hand-over: renders each frame to terminal bytes, and
    tells a waiting trial when a frame shows its marker."""

    def __init__(self, app: ConsoleApp) -> None:
        self.app = app
        self.original = app._display
        self.console = Console(file=io.StringIO(), force_terminal=True, width=app.size.width,
                               height=app.size.height, color_system="truecolor",
                               legacy_windows=False)
        self.frames = 0
        self.bytes = 0
        self.marker: str | None = None
        self.seen = asyncio.Event()
        self.seen_at = 0.0
        app._display = self.display  # type: ignore[method-assign]

    def display(self, screen, renderable) -> None:
        self.original(screen, renderable)
        if renderable is None:
            return
        render = getattr(renderable, "render_segments", None)
        data = render(self.console) if render is not None else ""
        self.frames += 1
        self.bytes += len(data)
        if self.marker is not None and self.marker in _ANSI.sub("", data):
            self.marker = None
            self.seen_at = time.perf_counter()
            self.seen.set()

    async def trial(self, app: ConsoleApp, key: str, marker: str,
                    timeout: float = 5.0) -> float:
        """Seconds from the key entering the app to the first frame with ``marker``."""
        self.seen.clear()
        self.marker = marker
        t0 = time.perf_counter()
        app.post_message(events.Key(key, key if len(key) == 1 else None))
        await asyncio.wait_for(self.seen.wait(), timeout)
        return self.seen_at - t0


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


async def until(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench/console.py: timed out waiting for {what}")
        await asyncio.sleep(0.05)


async def measure(app: ConsoleApp, client: InProcessClient, robot_tids: set[int],
                  args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    async with app.run_test(size=(120, 40)):
        hook = FrameHook(app)
        await until(lambda: app.state.pose is not None and app.functions
                    and app.w_map.lab_map is not None, 60, "the console to load")
        await asyncio.sleep(1.0)

        async def window(seconds: float) -> dict[str, float]:
            feed = app.feed
            assert feed is not None
            c0, t0, w0 = process_cpu(), thread_cpu(), time.perf_counter()
            p0, f0, m0 = feed.poses_received, hook.frames, app.w_map.frames
            await asyncio.sleep(seconds)
            c1, t1, w1 = process_cpu(), thread_cpu(), time.perf_counter()
            wall = w1 - w0
            robot = sum(t1.get(tid, 0.0) - t0.get(tid, 0.0) for tid in robot_tids)
            return {"wall_s": wall, "console_pct": 100 * (c1 - c0 - robot) / wall,
                    "robot_pct": 100 * robot / wall, "process_pct": 100 * (c1 - c0) / wall,
                    "pose_hz": (feed.poses_received - p0) / wall,
                    "frames_per_s": (hook.frames - f0) / wall,
                    "map_frames_per_s": (app.w_map.frames - m0) / wall}

        out["idle"] = await window(args.idle)
        # drive: leave the charger, then the move to the CEDEX of PickCedexCedex
        job = await asyncio.to_thread(client.call, "UnparkCharger")
        await until(lambda: client.job(job["id"])["state"] not in ("queued", "running"), 60,
                    "UnparkCharger")
        job = await asyncio.to_thread(client.call, "PickCedexCedex")
        await until(lambda: app.state.path is not None, 30, "the move to start")
        moving = await window(args.moving)
        moving["moved"] = app.state.path is not None or app.state.motion != "idle"
        out["moving"] = moving
        await asyncio.to_thread(client.abort)
        await until(lambda: client.job(job["id"])["state"] not in ("queued", "running"), 60,
                    "the abort")
        # the abort left the gripper unknown: state it, and close the dialog it opened
        await asyncio.to_thread(client.confirm_state, {"gripper": "empty"})
        await until(lambda: not app.state.unknown, 10, "the gripper known again")
        while len(app.screen_stack) > 1:
            app.pop_screen()
        await asyncio.sleep(0.5)

        # key to screen, local: the map drawn again with the next ellipse scale
        local = []
        for _ in range(args.trials):
            nxt = ELLIPSE_SCALES[(ELLIPSE_SCALES.index(app.w_map.ellipse_scale) + 1)
                                 % len(ELLIPSE_SCALES)]
            local.append(await hook.trial(app, "m", f"95%×{nxt:g} ·"))
            await asyncio.sleep(random.uniform(0.05, 0.25))
        # key to screen through the robot: a breakpoint, shown once the robot has it
        app.on_functions_table_chosen(type(app.w_functions).Chosen("LoadAndRunCentrifuge",
                                                                   run=False))
        view = app.w_script
        await until(lambda: view.script == "LoadAndRunCentrifuge" and view.has_focus, 10,
                    "the script view")
        robot_rt = []
        lines = [n for n, text in enumerate(view.lines, 1)
                 if text.strip() and not text.lstrip().startswith("#")]
        for k in range(args.trials):
            n = lines[k % len(lines)]
            view.cursor = n
            await asyncio.sleep(0.05)
            robot_rt.append(await hook.trial(app, "b", f"›●  {n:>3} "))
            app.post_message(events.Key("b", "b"))           # and off again, not timed
            await until(lambda n=n: ("LoadAndRunCentrifuge", n) not in app.state.breakpoints,
                        5, "the breakpoint cleared")
            await asyncio.sleep(random.uniform(0.05, 0.25))
        out["key_local_ms"] = [1000 * x for x in local]
        out["key_robot_ms"] = [1000 * x for x in robot_rt]
        out["frame_bytes"] = hook.bytes
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--idle", type=float, default=15.0, help="seconds standing still")
    ap.add_argument("--moving", type=float, default=15.0, help="seconds driving")
    ap.add_argument("--trials", type=int, default=40, help="key presses of each kind")
    ap.add_argument("--pose-rate", type=float, default=50.0, help="pose events per second")
    ap.add_argument("--realtime", action="store_true",
                    help="the robot on the real-time clock (default: paced at 1x)")
    args = ap.parse_args()

    load0 = os.getloadavg()[0]
    cfg = load_config(None, sim=True)
    robot = Robot(cfg, realtime=args.realtime)
    loc = robot.platform.localizer
    loc.settings = dataclasses.replace(loc.settings, pose_rate=args.pose_rate)
    if args.realtime:
        robot.start()
    else:
        robot.start_in_thread(pace=1.0)
    # the robot's threads: every one alive now but this (the console's event loop)
    robot_tids = set(thread_cpu()) - {threading.get_native_id()}
    client = InProcessClient(robot)
    app = ConsoleApp(client, robot_name="bench (sim)")
    try:
        res = asyncio.run(measure(app, client, robot_tids, args))
    finally:
        client.close()
    idle, moving = res["idle"], res["moving"]
    local, via = res["key_local_ms"], res["key_robot_ms"]
    clock = "real-time" if args.realtime else "paced 1x"
    print(f"robot clock {clock}; pose telemetry: {idle['pose_hz']:.1f} Hz standing, "
          f"{moving['pose_hz']:.1f} Hz driving (asked {args.pose_rate:g} Hz)")
    for name, w in (("standing", idle), ("driving", moving)):
        print(f"{name:>9}: console {w['console_pct']:5.1f} % of a core, robot "
              f"{w['robot_pct']:5.1f} %, process {w['process_pct']:5.1f} %; "
              f"{w['frames_per_s']:.1f} frames/s ({w['map_frames_per_s']:.1f} of the map) "
              f"over {w['wall_s']:.1f} s")
    for name, xs in (("key m (map)", local), ("key b (via robot)", via)):
        print(f"{name:>18}: p50 {pct(xs, 0.5):5.1f} ms  p95 {pct(xs, 0.95):5.1f} ms  "
              f"max {max(xs):5.1f} ms  mean {statistics.fmean(xs):5.1f} ms  (n={len(xs)})")
    load1 = os.getloadavg()[0]
    print(f"note: the machine's other load disturbs these (load average {load0:.1f} before, "
          f"{load1:.1f} after, {os.cpu_count()} cores); targets: console < 20 % of a core, "
          "key-to-screen p95 < 50 ms")
    worst_cpu = max(idle["console_pct"], moving["console_pct"])
    worst_p95 = max(pct(local, 0.95), pct(via, 0.95))
    print(json.dumps({
        "pose_hz": round(idle["pose_hz"], 1),
        "console_cpu_pct_standing": round(idle["console_pct"], 1),
        "console_cpu_pct_driving": round(moving["console_pct"], 1),
        "robot_cpu_pct_driving": round(moving["robot_pct"], 1),
        "frames_per_s_driving": round(moving["frames_per_s"], 1),
        "key_map_p50_ms": round(pct(local, 0.5), 1),
        "key_map_p95_ms": round(pct(local, 0.95), 1),
        "key_robot_p50_ms": round(pct(via, 0.5), 1),
        "key_robot_p95_ms": round(pct(via, 0.95), 1),
        "moved": bool(moving["moved"]),
        "load_average": round(max(load0, load1), 2),
        "targets_met": worst_cpu < 20.0 and worst_p95 < 50.0,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
