"""What an idle wait on the charger costs with the platform asleep (power save).

On the accelerated simulated lab (full sensor rates): the robot starts,
unparks and parks again, then ``Robot.idle_until(now + 4 h)`` sleeps through
the four hours (drives, lasers, gyro, localization and ground truth in their
power-save states) and wakes up. Figures: the wall seconds of that
``idle_until`` and the scheduler calls it processed (in all, and during the
sleep proper), the CAN frames and laser bytes in it, how long the sleep and
the wake took in clock seconds; for comparison the calls per clock second of
the same robot awake on its charger, and what four hours of that would cost
(calls, and wall seconds at the rate measured). Then a two-run soak through
the command line (``labbot soak --days 0.34 --every 4h --seed 1 --sim
--json``, unless ``--no-soak``): its wall time, runs and report.

The machine's other load disturbs the wall times (the lead re-measures on a
quiet machine).

    .venv/bin/python bench/sleep.py [--hours 4] [--no-soak]

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from labbot_core.api.robot import Robot  # noqa: E402
from labbot_core.api.types import JobState  # noqa: E402
from labbot_core.config import load_config  # noqa: E402
from labbot_core.events import Event  # noqa: E402


def _run(robot: Robot, function: str) -> None:
    job = robot.call(function)
    while job.state in (JobState.QUEUED, JobState.RUNNING):
        robot.clock.run_for(1.0)
    if job.state is not JobState.DONE:
        raise SystemExit(f"{function}: {job.state.value}: {job.error}")


def measure_idle(hours: float) -> dict[str, float]:
    cfg = load_config(sim=True, overrides={"sim.clock": "accelerated"})
    with tempfile.TemporaryDirectory(prefix="labbot-bench-sleep-") as tmp:
        robot = Robot(cfg, store_path=Path(tmp) / "labbot.db")
        try:
            robot.start()
            _run(robot, "UnparkCharger")
            _run(robot, "ParkCharger")
            clock = robot.clock
            bus = robot.platform.sim.can.bus
            # awake on the charger: the cost of a clock second at full sensor rates
            c0, w0 = clock.calls, time.perf_counter()
            clock.run_for(10.0)
            awake_calls = (clock.calls - c0) / 10.0
            awake_wall = (time.perf_counter() - w0) / 10.0
            marks: dict[str, tuple[int, int]] = {}

            def note(e: Event) -> None:
                marks[e.kind] = (clock.calls, bus.frames)
                if e.kind == "drive_state" and e.payload.get("state") == "starting" \
                        and "platform_sleep" in marks:
                    marks.setdefault("wake_begins", (clock.calls, bus.frames))

            unsub = robot.events.subscribe(note, kinds=["platform_sleep", "drive_state"])
            laser_bytes = [0]
            for laser in robot.platform.lasers:
                t = laser.transport
                write, to_host = t.write, t.to_host

                def w(data: bytes, _w=write) -> None:
                    laser_bytes[0] += len(data)
                    _w(data)

                def h(data: bytes, _h=to_host) -> None:
                    laser_bytes[0] += len(data)
                    _h(data)

                t.write, t.to_host = w, h  # type: ignore[method-assign]
            c0, f0, w0 = clock.calls, bus.frames, time.perf_counter()
            robot.idle_until(clock.now() + hours * 3600.0)
            wall = time.perf_counter() - w0
            unsub()
            s_calls, s_frames = marks["platform_sleep"]
            b_calls, b_frames = marks["wake_begins"]
            plat = robot.platform
            return {
                "hours": hours,
                "idle_wall_s": wall,
                "idle_calls": clock.calls - c0,
                "idle_can_frames": bus.frames - f0,
                "asleep_calls": b_calls - s_calls,
                "asleep_can_frames": b_frames - s_frames,
                "idle_laser_bytes": laser_bytes[0],
                "wake_s": plat.last_wake or 0.0,
                "wake_time_s": plat.wake_time,
                "awake_calls_per_s": awake_calls,
                "awake_wall_per_s": awake_wall,
                "awake_equivalent_calls": awake_calls * hours * 3600.0,
                "awake_equivalent_wall_s": awake_wall * hours * 3600.0,
            }
        finally:
            robot.close()


def measure_soak() -> dict[str, object]:
    cmd = [str(ROOT / ".venv" / "bin" / "labbot"), "soak", "--days", "0.34", "--every", "4h",
           "--seed", "1", "--sim", "--json"]
    if not Path(cmd[0]).exists():
        cmd = [sys.executable, "-m", "labconsole", *cmd[1:]]
    w0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
    wall = time.perf_counter() - w0
    try:
        rep = json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"soak_error": (out.stderr or out.stdout)[-500:], "soak_process_wall_s": wall}
    return {"soak_process_wall_s": wall, "soak_wall_s": rep["wall_s"],
            "soak_runs": rep["requested"], "soak_succeeded": rep["succeeded"],
            "soak_ok": rep["ok"], "soak_sim_s": rep["sim_s"],
            "soak_run_wall_s": [r["wall_s"] for r in rep["runs"]]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=4.0)
    ap.add_argument("--no-soak", action="store_true")
    args = ap.parse_args()
    fig: dict[str, object] = dict(measure_idle(args.hours))
    print(f"idle_until(+{args.hours:g} h) asleep: {fig['idle_wall_s']:.3f} s wall, "
          f"{fig['idle_calls']} scheduler calls ({fig['asleep_calls']} while asleep), "
          f"{fig['idle_can_frames']} CAN frames ({fig['asleep_can_frames']} while asleep), "
          f"{fig['idle_laser_bytes']} laser bytes")
    print(f"wake-up {fig['wake_s']:.3f} s (wake_time now {fig['wake_time_s']:.3f} s)")
    print(f"awake on the charger: {fig['awake_calls_per_s']:.0f} calls and "
          f"{1e3 * fig['awake_wall_per_s']:.1f} ms wall per clock second; "
          f"{args.hours:g} h of that: {fig['awake_equivalent_calls']:.3g} calls, "
          f"{fig['awake_equivalent_wall_s']:.0f} s wall")
    if not args.no_soak:
        fig.update(measure_soak())
        if "soak_wall_s" in fig:
            print(f"soak, 2 runs (labbot soak --days 0.34 --every 4h --seed 1): "
                  f"{fig['soak_wall_s']:.1f} s wall in the soak "
                  f"({fig['soak_process_wall_s']:.1f} s for the process), "
                  f"{fig['soak_succeeded']}/{fig['soak_runs']} succeeded, ok={fig['soak_ok']}; "
                  f"per run {', '.join(f'{w:.1f}' for w in fig['soak_run_wall_s'])} s")
        else:
            print(f"soak failed: {fig['soak_error']}")
    print("note: other helpers share this machine; wall times are disturbed")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()
