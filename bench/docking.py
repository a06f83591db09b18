"""Docking and obstacle-stop benchmark on the simulated lab (full sensor noise).

Part 1: seeded dockings between random stations of biolab.toml, one after
the other on one simulated lab: the true final deviation (position and
heading against the station's docking pose) p50/p95/max, the travel time
against the ideal time of the trapezoidal profiles (segments and turns), and
the simulation's real-time factor.

Part 2: seeded obstacle scenarios. The platform drives straight down the
aisle south of the island bench at full speed; a person steps in from the
side at a random distance ahead. Counted: contacts (the platform's footprint
touching the person's circle), separately for people who step in farther
than the stopping distance (the field's design case: must be zero) and
closer (nothing can stop in time); and the stop latency from the first
intrusion into the protective field to standstill. "Step in farther" is
measured when the field first sees the person: the distance along the path
from the platform's front to the near edge of the person's place on the path
(where they will stand), against the stopping distance at that speed.

    python bench/docking.py [--dockings N] [--scenarios M] [--seed S]

The last line printed is a JSON object with every figure.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from labbot_core.config import load_config  # noqa: E402
from labbot_core.events import EventBus  # noqa: E402
from labbot_core.geometry import Pose2D, wrap_angle  # noqa: E402
from labbot_core.motion.controller import MotionError  # noqa: E402
from labbot_core.motion.profile import TrapezoidProfile  # noqa: E402
from labbot_core.motion.settings import MotionParams  # noqa: E402
from labbot_core.planning import load_map  # noqa: E402
from labbot_core.platform import build_platform  # noqa: E402
from labbot_core.sim.people import Person  # noqa: E402
from labbot_core.timing import Scheduler  # noqa: E402


def pct(a: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(a), q)) if a else float("nan")


def ideal_time(path: list[tuple[float, float]], heading0: float, final: float,
               p: MotionParams) -> float:
    """The profiles' own duration for the path: every turn in place and every segment."""
    total = 0.0
    h = heading0
    for a, b in itertools.pairwise(path):
        seg = math.atan2(b[1] - a[1], b[0] - a[0])
        turn = abs(wrap_angle(seg - h))
        if turn > p.min_turn:
            total += TrapezoidProfile(turn, p.max_turn_rate, p.max_turn_accel).duration
        total += TrapezoidProfile(math.dist(a, b), p.max_speed, p.max_accel).duration
        h = seg
    total += TrapezoidProfile(abs(wrap_angle(final - h)), p.max_turn_rate,
                              p.max_turn_accel).duration
    return total


def dockings(n: int, seed: int) -> dict:
    cfg = load_config(sim=True, overrides={"sim.seed": seed})
    lab = load_map(cfg["robot.map"])
    clock = Scheduler()
    p = build_platform(cfg, clock, EventBus(clock), lab)
    clock.run_until_complete(clock.spawn(p.start()), timeout=30)
    rng = np.random.default_rng(seed)
    names = [s.name for s in lab.stations]
    here = "charger"
    pos, head, ratio = [], [], []
    failures = 0
    sim0, wall0 = clock.now(), time.perf_counter()
    for k in range(n):
        target = str(rng.choice([s for s in names if s != here]))
        start_heading = p.localizer.estimate().pose.phi
        t0 = clock.now()
        try:
            result = clock.run_until_complete(clock.spawn(p.motion.move_to(target)),
                                              timeout=900)
        except MotionError as exc:
            failures += 1
            print(f"docking {k} at {target} failed: {exc}", flush=True)
            break
        st = lab.station(target)
        truth = p.sim.truth.pose()
        pos.append(math.hypot(truth.x - st.x, truth.y - st.y))
        head.append(abs(math.degrees(wrap_angle(truth.phi - st.heading))))
        ideal = ideal_time(result.path, start_heading, st.heading, p.motion.params)
        ratio.append((clock.now() - t0) / ideal)
        here = target
    wall = time.perf_counter() - wall0
    sim = clock.now() - sim0
    p.close()
    return {"dockings": len(pos), "failures": failures,
            "position_mm": {"p50": pct(pos, 50) * 1e3, "p95": pct(pos, 95) * 1e3,
                            "max": max(pos) * 1e3},
            "heading_deg": {"p50": pct(head, 50), "p95": pct(head, 95), "max": max(head)},
            "travel_time_over_ideal": {"p50": pct(ratio, 50), "p95": pct(ratio, 95)},
            "sim_s": sim, "wall_s": wall, "real_time_factor": sim / wall}


def obstacle(seed: int, cfg_seed: int) -> dict:
    """One scenario: drive east along y = 2.2 at full speed, a person steps in ahead."""
    rng = np.random.default_rng(seed)
    cfg = load_config(sim=True, overrides={"sim.seed": cfg_seed + seed,
                                           "motion.resume": "auto",
                                           "motion.clear_time": 1.0})
    lab = load_map(cfg["robot.map"])
    clock = Scheduler()
    p = build_platform(cfg, clock, EventBus(clock), lab, start=Pose2D(3.9, 2.2, 0.0))
    clock.run_until_complete(clock.spawn(p.start()), timeout=30)
    radius = lab.robot_radius
    task = clock.spawn(p.motion.forward(4.3))
    # wait until the platform cruises, a random while
    t_in = clock.now() + 2.2 + rng.uniform(0.0, 1.5)
    clock.run_until(t_in)
    truth = p.sim.truth
    pose = truth.pose()
    v = truth.velocity()[0]
    ahead = rng.uniform(0.0, 1.6)                 # person's near edge ahead of the front
    person_r = 0.25
    side = 1.0 if rng.random() < 0.5 else -1.0
    walk = rng.uniform(0.8, 1.6)                  # m/s
    stay = rng.uniform(2.0, 5.0)
    lateral0 = side * 1.0
    x_p = pose.x + radius + ahead + person_r
    path = ((x_p, 2.2 + lateral0), (x_p, 2.2))
    person = Person(path, walk, clock.now(), clock.now() + abs(lateral0) / walk + stay,
                    person_r)
    p.sim.crowd.add(person)
    field = p.motion.field
    min_gap = math.inf
    intrusion_t = None
    intrusion_gap = None
    step_in_gap = None
    intrusion_v = None
    stop_t = None
    while not task.done() and clock.now() < t_in + 60.0:
        clock.run_for(0.005)
        now = clock.now()
        tp = truth.pose()
        at = person.position(now)
        if at is None:
            continue
        gap = math.hypot(at[0] - tp.x, at[1] - tp.y) - radius - person_r
        min_gap = min(min_gap, gap)
        if intrusion_t is None:
            speed = truth.velocity()[0]
            shape = field.shape(speed)
            rx, ry = tp.relative(*at)
            # the person's circle overlapping the field (its nearest point inside)
            near_x = rx - person_r * (1 if rx > 0 else -1)
            if shape.contains(np.array([near_x]), np.array([ry]))[0] or \
                    shape.contains(np.array([rx]), np.array([abs(ry) - person_r]))[0]:
                intrusion_t, intrusion_gap, intrusion_v = now, gap, speed
                # where the person will stand (on the path), ahead of the platform's front
                step_in_gap = (x_p - person_r) - (tp.x + radius)
        elif stop_t is None and abs(truth.velocity()[0]) < 0.001:
            stop_t = now
    with contextlib.suppress(MotionError, TimeoutError):
        clock.run_until_complete(task, timeout=120)
    p.close()
    stopping = field.stopping_distance(intrusion_v or v)
    return {"seed": seed, "contact": min_gap < 0.0, "min_gap_m": min_gap,
            "intrusion_gap_m": intrusion_gap, "speed": intrusion_v,
            "stopping_distance_m": stopping,
            "step_in_gap_m": step_in_gap,
            # the design case: the person's place on the path lies beyond the stopping
            # distance when the field first sees them (the euclidean gap while they are still
            # beside the path says nothing about where they will stand)
            "farther_than_stopping": (step_in_gap or 0.0) > stopping,
            "latency_s": (stop_t - intrusion_t) if (stop_t and intrusion_t) else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dockings", type=int, default=100)
    ap.add_argument("--scenarios", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    d = dockings(args.dockings, args.seed)
    print(f"{d['dockings']} dockings: position p50 {d['position_mm']['p50']:.1f} p95 "
          f"{d['position_mm']['p95']:.1f} max {d['position_mm']['max']:.1f} mm; heading p50 "
          f"{d['heading_deg']['p50']:.3f} p95 {d['heading_deg']['p95']:.3f} max "
          f"{d['heading_deg']['max']:.3f} deg; travel/ideal p50 "
          f"{d['travel_time_over_ideal']['p50']:.2f}; real-time factor "
          f"{d['real_time_factor']:.1f}", flush=True)
    runs = [obstacle(k, args.seed * 1000) for k in range(args.scenarios)]
    far = [r for r in runs if r["farther_than_stopping"] and r["intrusion_gap_m"] is not None]
    near = [r for r in runs if not r["farther_than_stopping"] and r["intrusion_gap_m"] is not None]
    lat = [r["latency_s"] for r in runs if r["latency_s"] is not None]
    o = {"scenarios": len(runs), "with_intrusion": len(far) + len(near),
         "farther_than_stopping": len(far), "contacts_farther": sum(r["contact"] for r in far),
         "closer_than_stopping": len(near), "contacts_closer": sum(r["contact"] for r in near),
         "stop_latency_s": {"p50": pct(lat, 50), "p95": pct(lat, 95),
                            "max": max(lat) if lat else None},
         "min_gap_farther_m": min((r["min_gap_m"] for r in far), default=None)}
    print(f"{o['scenarios']} obstacle scenarios: {o['farther_than_stopping']} stepped in "
          f"farther than the stopping distance ({o['contacts_farther']} contacts, closest "
          f"{(o['min_gap_farther_m'] or 0) * 1e3:.0f} mm), {o['closer_than_stopping']} closer "
          f"({o['contacts_closer']} contacts); stop latency p50 "
          f"{o['stop_latency_s']['p50']:.3f} s p95 {o['stop_latency_s']['p95']:.3f} s",
          flush=True)
    print(json.dumps({"benchmark": "docking", "seed": args.seed, "docking": d, "obstacles": o}))


if __name__ == "__main__":
    main()
